# Issue 27 on one GPU, in one device call (docs/scale.md): whole `swarm-sim fly` processes phase by phase (phases_s):
# the 100,000-robot random crossing for its full default duration (1,303.9 simulated s, 44 segments), a
# 1,000,000-robot grid formation for 5 s, then quadrotor mode at 100,000 robots (grid, 2 s) with the time left;
# optionally first the million-robot bench (tools/measure/scale_bench.py: ms per control step, real-time factor,
# device memory per robot).
# Results: $OUT/scale1m.jsonl (bench rows), $OUT/fly*.json (summaries), $OUT/fly*.err (stderr, process wall and peak
# RSS), and one report on stdout.
# `fly --verbose` writes a line per flight segment (its time, compile wait, loads against capacities, reruns and
# programs compiled ahead) and, when `timeout` cuts a flight, the phases until then, all in $OUT/fly*.err.
# Sizes and time limits can be lowered (a smoke test on the CPU): FLY_RANDOM, RANDOM_DURATION (default: fly's own),
# FLY_GRID, GRID_DURATION, QUAD_ROBOTS, FLY_RANDOM_S, FLY_GRID_S, QUAD_S (seconds each, 0 skips that flight; every
# one also ends by the call's deadline, TOTAL, default 600 s, less 25 s: run.sh flight_limit); BENCH=1 runs the bench
# first (BENCH_ROBOTS, BENCH_STEPS, BENCH_S; measured 2026-12-20, docs/scale.md).
BENCH_ROBOTS=${BENCH_ROBOTS:-1000000} BENCH_STEPS=${BENCH_STEPS:-200}
FLY_RANDOM=${FLY_RANDOM:-100000} FLY_GRID=${FLY_GRID:-1000000} GRID_DURATION=${GRID_DURATION:-5}
if [ "${BENCH:-0}" != 0 ]; then
  timeout "${BENCH_S:-170}" python3 tools/measure/scale_bench.py --robots "$BENCH_ROBOTS" --modes sparse-linear \
    --steps "$BENCH_STEPS" --repeats 2 > "$OUT/scale1m.jsonl" 2> "$OUT/bench.err"
  echo "== scale_bench --robots $BENCH_ROBOTS (exit $?)"
fi
fly() {  # name, limit in s (0: skip), then fly flags: $OUT/NAME.json and $OUT/NAME.err (the process's wall, peak RSS)
  local name=$1 limit; shift
  limit=$(flight_limit 600 "$1"); shift
  [ "$limit" -gt 0 ] || { echo "== fly $name skipped (no time left or asked to)"; return; }
  /usr/bin/time -f "process wall_s=%e peak_rss_kb=%M" timeout "$limit" python3 -m swarm_sim.cli fly --json --verbose "$@" \
    > "$OUT/$name.json" 2> "$OUT/$name.err"
  echo "== fly $* (exit $?)"
}
fly fly_random "${FLY_RANDOM_S:-220}" --robots "$FLY_RANDOM" --formation random ${RANDOM_DURATION:+--duration "$RANDOM_DURATION"}
fly fly_grid "${FLY_GRID_S:-150}" --robots "$FLY_GRID" --formation grid --duration "$GRID_DURATION"
fly fly_quad "${QUAD_S:-150}" --dynamics quadrotor --robots "${QUAD_ROBOTS:-100000}" --formation grid --duration 2
python3 - "$OUT" <<'PY'
import json, re, sys
from pathlib import Path
out = Path(sys.argv[1])
bench = out / "scale1m.jsonl"
for line in bench.read_text().splitlines() if bench.exists() else []:
    r = json.loads(line)
    print(f"bench {r['robots']:,} robots on {r['device']}: {r['ms_per_step']} ms/step, {r['real_time_factor']}x real time, "
          f"{r['device_kb_per_robot']} kB/robot ({r['device_mb']} MB program, device peak {r['device_peak_mb']} MB), "
          f"compile {r['compile_s']} s, host {r['host_s']}")
for name in ("fly_random", "fly_grid", "fly_quad"):
    if not (out / f"{name}.err").exists():  # skipped
        continue
    err = (out / f"{name}.err").read_text() if (out / f"{name}.err").exists() else ""
    wall = re.search(r"process wall_s=([\d.]+) peak_rss_kb=(\d+)", err)
    text = (out / f"{name}.json").read_text().strip() if (out / f"{name}.json").exists() else ""
    lines = err.splitlines()
    segments = [line for line in lines if line.startswith("segment ")]
    compiled = sum(", compile " in line for line in segments)
    print(f"{name}: {len(segments)} segments flown ({sum('!' in line for line in segments)} over capacity, "
          f"{compiled} waited on a compilation, "
          f"{sum('compiled ahead for it' in line for line in lines)} with a program compiled ahead, "
          f"{sum('compiling ahead' in line for line in lines)} compiled ahead); segments with a compile wait:")
    print("\n".join(f"  {line}" for line in segments if "compile" in line) or "  none")
    if not text:
        cut = [i for i, line in enumerate(lines) if line.startswith("swarm-sim: phases until interrupted")]
        shown = lines[cut[0]:] if cut else lines[-12:]
        print(f"{name}: no summary; last segment: {segments[-1] if segments else None}")
        print("\n".join(f"  {line}" for line in shown))
        continue
    s = json.loads(text)
    process = float(wall.group(1)) if wall else None
    rate = f"{s['sim_time_s'] / process:.2f}x real time end to end" if process else "no process wall"
    flight = s["phases_s"].get("flight", 0.0)
    rss = f", peak RSS {int(wall.group(2)) / 1e6:.2f} GB" if wall else ""
    print(f"{name}: {s['robots']:,} robots, {s['sim_time_s']} s simulated in {process} s process wall ({rate}{rss}); "
          f"flight phase {flight} s ({s['sim_time_s'] / max(flight, 1e-9):.1f}x real time); "
          f"{s['robots_at_goal']:,} at goal, {s['collisions']} pairs; cell list {s.get('cell_list')}")
    print(f"  phases_s {s['phases_s']}")
PY
