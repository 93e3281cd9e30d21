#!/usr/bin/env bash
# What training and physics cost on one GPU, in one device call (issues 11 and 13): first the physics alone
# (`swarm-sim bench` of both physics modes at 11 and 1,001 robots, nothing else on the card), then three training
# runs at once: the CPU recipe of a 10-robot policy (the same command the CPU timing in docs/learning.md ran), the
# command of policies/gppo_10robots.msgpack, and the quadrotor policy's command. Needs the Python 3.12 wheels of
# tools/gpu_bench.sh in .whl/ (carry [".whl"]). Results in $OUT: bench-*.json, <run>.log and <run>.summary.json,
# runs.tgz, versions.txt. PARTS="bench" or PARTS="train" runs one half (default both: two calls fit 10 minutes each).
PARTS=${PARTS:-bench train}
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
[[ $PARTS == *bench* ]] && for dyn in velocity quadrotor; do
  timeout "${BENCH_S:-60}" python3 -m swarm_sim.cli bench --robots 11,1001 --engines mjx --dynamics "$dyn" --json \
    > "$OUT/bench-$dyn.json" 2> "$OUT/bench-$dyn.err"; echo "bench $dyn exit $?"; cat "$OUT/bench-$dyn.json"
done
[[ $PARTS == *train* ]] || exit 0
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.25  # three training processes share the card
recipe=(--algo gppo --reward per_robot --scenario density --k 6 --proximity inverse --teacher reactive)
gpu_train teach-10 "${recipe[@]}" --robots 10 --worlds 64 --updates 200 --eval-every 25 --eval-episodes 50 &
gpu_train long-10 --algo gppo --reward per_robot --scenario density --robots 10 --worlds 512 --updates 1200 &
gpu_train quad-odd-8 "${recipe[@]}" --robots 8 --dynamics quadrotor --odd --worlds 128 --updates 150 --eval-every 25 \
  --eval-episodes 50 &
wait
tar czf "$OUT/runs.tgz" runs
