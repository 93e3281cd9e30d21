#!/usr/bin/env bash
# Every GPU measurement of swarm-sim in one run (device tool): installs the carried wheels
# (.whl: mujoco, mujoco-core, mujoco-mjx, trimesh, glfw, pyopengl for Python 3.12), then runs
# `swarm-sim bench` for MJX and MuJoCo C and a GPG training timing. Results land in $OUT.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
run() { python3 -m swarm_sim.cli bench --json "$@"; }
{
  run --engines mjx --robots 11 --worlds 1024,4096,16384,65536
  run --engines mjx --robots 1001 --worlds 11,45,180,720
  run --engines mjx --robots 3,101 --worlds 1000,10000
  run --engines mujoco-c --robots 11 --worlds 1024,16384,65536
  run --engines mujoco-c --robots 1001 --worlds 16,180
  run --engines mjx-swarm --robots 11 --worlds 1024,16384
} 2> "$OUT/bench.err" | tee "$OUT/bench.jsonl"
# training throughput on one GPU: updates per second of the default GPG update
python3 tools/train_throughput.py --worlds 256,4096 --robots 3,10 2>&1 | tee "$OUT/train.txt"
