# The GPU rows of docs/scale.md: wall time and memory per control step of one world at N = 1e3, 1e4, 1e5 (sparse
# graph, linear physics; dense against sparse at 1,024 and 4,096 besides; tools/measure/scale_bench.py), then whole
# `swarm-sim fly` processes at 100,000 robots (the benchmark's random scenario) and 10,000 (grid). FLY_S bounds each
# flight (default 240 s). Results: $OUT/scale.jsonl, bench.err, fly100k.jsonl/.err, fly10k.jsonl/.err.

# shellcheck disable=SC2086  # the first argument is a list of flags
scale_bench() { timeout "${2:-200}" python3 tools/measure/scale_bench.py $1 2>>"$OUT/bench.err"; }
{
  scale_bench "--robots 1000,10000,100000 --modes sparse-linear --steps 200 --repeats 3" 200
  scale_bench "--robots 1024,4096 --modes dense-linear,sparse-linear --steps 100 --repeats 2" 80
} | tee "$OUT/scale.jsonl"
fly() { /usr/bin/time -f "wall_s=%e peak_rss_kb=%M" timeout "${FLY_S:-240}" python3 -m swarm_sim.cli fly --json "$@"; }
fly --robots 100000 --formation random > "$OUT/fly100k.jsonl" 2> "$OUT/fly100k.err"
cat "$OUT/fly100k.jsonl"; grep wall_s "$OUT/fly100k.err"
fly --robots 10000 --formation grid > "$OUT/fly10k.jsonl" 2> "$OUT/fly10k.err"
cat "$OUT/fly10k.jsonl"; grep wall_s "$OUT/fly10k.err"
