#!/usr/bin/env bash
# The scale measurements of docs/scale.md on one GPU, in one device call: wall time and memory per control step of
# one world at N = 1e3, 1e4, 1e5 (sparse graph, linear physics; dense vs sparse at 1,024 and 4,096 besides), then
# whole `swarm-sim fly` processes at 100,000 robots (the benchmark's random scenario) and 10,000 (grid).
# Needs the Python 3.12 wheels of tools/gpu_bench.sh in .whl/.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
bench() { timeout "${2:-200}" python3 tools/scale_bench.py $1 2>>"$OUT/bench.err"; }
{
  bench "--robots 1000,10000,100000 --modes sparse-linear --steps 200 --repeats 3" 200
  bench "--robots 1024,4096 --modes dense-linear,sparse-linear --steps 100 --repeats 2" 80
} | tee "$OUT/scale.jsonl"
fly() { /usr/bin/time -f "wall_s=%e peak_rss_kb=%M" timeout "${FLY_S:-240}" python3 -m swarm_sim.cli fly --json "$@"; }
# whole processes: the 100,000-robot benchmark scenario for its full default duration, and the 10,000-robot grid
fly --robots 100000 --formation random > "$OUT/fly100k.jsonl" 2> "$OUT/fly100k.err"
cat "$OUT/fly100k.jsonl"; grep wall_s "$OUT/fly100k.err"
fly --robots 10000 --formation grid > "$OUT/fly10k.jsonl" 2> "$OUT/fly10k.err"
cat "$OUT/fly10k.jsonl"; grep wall_s "$OUT/fly10k.err"
