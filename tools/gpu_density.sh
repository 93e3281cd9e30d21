#!/usr/bin/env bash
# Issues 11 and 13 on one GPU in one device call: train graph-PPO variants at once (sharing the GPU: the default
# policy's recipe with the odd actor, with ORCA or the reactive rule as teacher, a longer horizon, one on the
# quadrotor), then fly them and the
# classical controllers through `swarm-sim eval --suite density`. Installs the carried wheels (.whl: mujoco,
# mujoco-core, mujoco-mjx, trimesh, glfw, pyopengl, pyrvo for Python 3.12). Results land in $OUT: runs.tgz, *.log,
# density/ (the suite's results folder), versions.txt.
#   TRAIN=1 (default) trains the variants below for at most LIMIT s each; BENCH=1 measures both physics modes; SUITE="--robots ... flags" runs the suite
#   with those extra flags (policies: every trained run plus POLICIES). runs.tgz carried from an earlier call is
#   unpacked first, so a second call can fly without training.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.2  # four processes share the card
LIMIT=${LIMIT:-300}
UPDATES=${UPDATES:-800}
WORLDS=${WORLDS:-512}
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz
train() { gpu_train "$1" --worlds "$WORLDS" --updates "$UPDATES" "${@:2}"; }  # name, then swarm-sim train flags
if [ "${TRAIN:-1}" = 1 ]; then
  common=(--algo gppo --reward per_robot --scenario density --k 6 --proximity inverse --odd)
  # ORCA labels on the host (RVO2, ~70 us per 16-robot world-step): its runs take fewer worlds than the GPU could
  orca=(--teacher orca --robots 16 --eval-every 25 --eval-episodes 50)
  train orca-16 "${common[@]}" "${orca[@]}" --worlds 128 --updates 300 &
  train orca-16-h200 "${common[@]}" "${orca[@]}" --worlds 64 --updates 200 --horizon 200 &
  train reactive-16 "${common[@]}" --teacher reactive --robots 16 &
  train orca-quad-16 "${common[@]}" "${orca[@]}" --worlds 64 --updates 200 --dynamics quadrotor &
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
