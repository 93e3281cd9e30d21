#!/usr/bin/env bash
# Everything this session needs from one GPU, in one device call (each part bounded by its own timeout, results in
# $OUT as they finish): the scale run of docs/scale.md (time and memory per control step at 1e3, 1e4, 1e5 robots;
# a 100,000-robot `fly`), the quadrotor mode's cost against the velocity mode (docs/quadrotor.md), and a
# density-suite run of the shipped policies against the classical controllers (docs/learning.md).
# Needs the Python 3.12 wheels of tools/gpu_bench.sh in .whl/ (carry [".whl"]).
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
NO_INSTALL=1 timeout "${SCALE_S:-300}" bash "$(dirname "$0")/gpu_scale.sh"  # step cost at 1e3-1e5, the 100k fly
for dyn in velocity quadrotor; do
  timeout 45 python3 -m swarm_sim.cli bench --robots 11,1001 --engines mjx --dynamics "$dyn" --json \
    > "$OUT/bench-$dyn.json" 2> "$OUT/bench-$dyn.err"; echo "bench $dyn exit $?"; cat "$OUT/bench-$dyn.json"
done
timeout "${SUITE_S:-150}" python3 -m swarm_sim.cli eval --suite density --robots 64,256 --flight-seeds 4 --scenarios swap,random \
  --out "$OUT/density" --no-progress --compile-cache none > "$OUT/suite.log" 2>&1; echo "suite exit $?"; tail -n 2 "$OUT/suite.log"
