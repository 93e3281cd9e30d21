#!/usr/bin/env bash
# Issue 11 on one GPU in one device call: train graph-PPO variants of the default policy's recipe at once (sharing the
# GPU; ORCA's labels on the host's cores), then, in a later call, fly them and the classical controllers through
# `swarm-sim eval --suite density`. Installs the carried wheels (.whl: mujoco, mujoco-core, mujoco-mjx, trimesh, glfw,
# pyopengl, pyrvo, msgpack, tqdm for Python 3.12). Results land in $OUT: runs.tgz, *.log, density.tgz (the suite's
# results folder), versions.txt.
#   TRAIN=1 (default) trains the variants below for at most LIMIT s each; BENCH=1 measures both physics modes; SUITE="--robots ... flags" runs the suite
#   with those extra flags (policies: every trained run plus POLICIES). runs.tgz carried from an earlier call is
#   unpacked first, so a second call can fly without training.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.1  # eight processes share the card
LIMIT=${LIMIT:-450}
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz
if [ "${TRAIN:-1}" = 1 ]; then
  # the command of policies/gppo_16robots.msgpack (ORCA teacher, inverse channel), then one change or two each:
  # a longer horizon, the teacher kept on for the whole run, a larger collision penalty, neighbours' relative velocities
  # observed (--closing-velocity); tighter layouts (--area-per-robot 2.5) were worse on the CPU (docs/learning.md)
  recipe=(--algo gppo --reward per_robot --scenario density --robots 16 --k 6 --proximity inverse --teacher orca
    --worlds 64 --updates 200 --eval-every 25 --eval-episodes 50)
  gpu_train base "${recipe[@]}" &
  gpu_train h200 "${recipe[@]}" --horizon 200 &
  gpu_train teach-all "${recipe[@]}" --teacher-share 1.0 &
  gpu_train pen20 "${recipe[@]}" --collision-penalty 20 &
  gpu_train cv "${recipe[@]}" --closing-velocity &
  gpu_train cv-h200 "${recipe[@]}" --closing-velocity --horizon 200 &
  gpu_train cv-pen20 "${recipe[@]}" --closing-velocity --collision-penalty 20 &
  gpu_train cv-teach-all "${recipe[@]}" --closing-velocity --teacher-share 1.0 &
  wait
  tar czf "$OUT/runs.tgz" runs
fi
if [ "${BENCH:-0}" = 1 ]; then  # issue 13: quadrotor against velocity mode per simulated second
  for dyn in velocity quadrotor; do
    timeout 120 python3 -m swarm_sim.cli bench --robots 11,1001 --engines mjx --dynamics "$dyn" --json \
      > "$OUT/bench-$dyn.json" 2> "$OUT/bench-$dyn.log"; echo "bench $dyn exit $?"; cat "$OUT/bench-$dyn.json"
  done
fi
if [ -n "${SUITE:-}" ]; then
  policies=$(ls -d runs/*/ 2>/dev/null | sed 's#/$##' | tr '\n' ',')${POLICIES:-policies/gppo_10robots.msgpack}
  # shellcheck disable=SC2086
  timeout "${SUITE_LIMIT:-400}" python3 -m swarm_sim.cli eval --suite density --policies "$policies" $SUITE \
    --out /tmp/density --no-progress --compile-cache none > "$OUT/suite.log" 2>&1
  echo "suite exit $?"; tail -n 3 "$OUT/suite.log"
fi
# the results folder as one archive (a folder of many files may not come back from the device), the report beside it
[ -d /tmp/density ] && tar czf "$OUT/density.tgz" -C /tmp density && cp /tmp/density/report.md "$OUT/" 2>/dev/null
