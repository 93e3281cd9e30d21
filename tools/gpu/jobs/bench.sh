# The throughput tables of docs/benchmarks.md: `swarm-sim bench` of MJX and MuJoCo C at 3 to 1,001 robots over
# many worlds, then GPG updates per second (tools/measure/train_throughput.py). Results: $OUT/bench.jsonl (one row per
# case), bench.err, train.txt.

bench() { python3 -m swarm_sim.cli bench --json "$@"; }
{
  bench --engines mjx --robots 11 --worlds 1024,4096,16384,65536
  bench --engines mjx --robots 1001 --worlds 11,45,180,720
  bench --engines mjx --robots 3,101 --worlds 1000,10000
  bench --engines mujoco-c --robots 11 --worlds 1024,16384,65536
  bench --engines mujoco-c --robots 1001 --worlds 16,180
  bench --engines mjx-swarm --robots 11 --worlds 1024,16384
} 2> "$OUT/bench.err" | tee "$OUT/bench.jsonl"
python3 tools/measure/train_throughput.py --worlds 256,4096 --robots 3,10 2>&1 | tee "$OUT/train.txt"
