#!/usr/bin/env bash
# Airframe-robust graph PPO on one GPU in one device call (device tool): variants of the recipe trained side by side
# on randomised airframes (latency, lag, gain, a second-order stage, noise, quadrotor worlds), then a validation slice
# of the robustness grid at a swarm size the benchmark does not report (32 robots), so the pick is not made on
# the benchmark's own flights. Results in $OUT: runs.tgz, validation.json (the suite's results), the run logs.
# VARIANTS="A B" trains only those; TRAIN=0 with runs.tgz carried validates only.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.12}
LIMIT=${LIMIT:-330}
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz
base=(--algo gppo --reward per_robot --scenario density --robots 16 --k 6 --proximity inverse --closing-velocity
      --teacher orca --worlds 64 --updates "${UPDATES:-200}" --eval-every 25 --eval-episodes 50)
rand=(--latency 2 --randomise-lag 0.05,0.3 --randomise-gain 0.8,1.1 --second-order-share 0.3 --pos-noise 0.01
      --vel-noise 0.02)
common=("${base[@]}" "${rand[@]}" --command-history 3 --quadrotor-share 0.25 --settle-penalty 0.5 --odd)
declare -A recipe=(
  [A]="${common[*]}"
  [B]="${common[*]} --collision-margin 0.3"
  [C]="${common[*]} --teacher-share 0.8"
  [D]="${common[*]} --collision-margin 0.3 --teacher-share 0.8 --updates 400"
  [E]="${common[*]} --collision-margin 0.3 --collision-penalty 10"
  [F]="${base[*]} ${rand[*]} --command-history 3 --settle-penalty 0.5 --odd --collision-margin 0.3"
)
if [ "${TRAIN:-1}" = 1 ]; then
  for v in ${VARIANTS:-A B C D E F}; do
    # shellcheck disable=SC2086  # the recipe is a list of flags
    gpu_train "air-$v" ${recipe[$v]} &
  done
  wait
  tar czf "$OUT/runs.tgz" runs
fi
runs=$(ls -d runs/air-*/ 2>/dev/null | sed 's:/$::' | tr '\n' ',' | sed 's/,$//')
timeout "${FLY_LIMIT:-200}" python3 -m swarm_sim.cli eval --suite robustness --robots 32 --flight-seeds 3 \
  --scenarios swap,random --airframes nominal,latency-1,latency-2,overshoot-0.5,quadrotor,quadrotor-latency-1-gain-0.9 \
  --policies "$runs" --controllers orca --shielded none --out /tmp/validation --no-progress > /tmp/validation.log 2>&1
echo "validation exit $?"; tail -n 3 /tmp/validation.log
cp /tmp/validation/results.json "$OUT/validation.json" 2>/dev/null
cat /tmp/air-*.log > "$OUT/train.log" 2>/dev/null
