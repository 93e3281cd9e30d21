#!/usr/bin/env bash
# The density benchmark (`swarm-sim eval --suite density`) on one GPU in one device call, in parts that each write
# their own results folder within their own time limit, so a part that runs out of time loses only itself.
# Needs the Python 3.12 wheels in .whl/ (tools/gpu_env.sh) and the policies named in POLICIES (carry run folders).
#   PARTS: ;-separated suite flags, one part each (default: 256 robots, 20 seeds, every scenario; then 1,024 robots,
#   4 seeds, swap and random). LIMITS: seconds per part, space-separated. Results: $OUT/density-<i>.tgz, suite-<i>.log.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
POLICIES=${POLICIES:-policies/gppo_closing_16robots.msgpack}
PARTS=${PARTS:-"--robots 256 --flight-seeds 20 --controllers goto,reactive,orca;--robots 1024 --flight-seeds 4 --scenarios random,swap --controllers reactive,orca"}
read -ra limits <<< "${LIMITS:-330 230}"
IFS=';' read -ra parts <<< "$PARTS"
for i in "${!parts[@]}"; do
  # shellcheck disable=SC2086
  /usr/bin/time -f "part $i wall_s=%e" timeout "${limits[$i]:-300}" python3 -m swarm_sim.cli eval --suite density \
    --policies "$POLICIES" ${parts[$i]} --out "/tmp/density-$i" --no-progress --compile-cache none > "$OUT/suite-$i.log" 2>&1
  echo "part $i (${parts[$i]}) exit $?"; tail -n 4 "$OUT/suite-$i.log"
  [ -d "/tmp/density-$i" ] && tar czf "$OUT/density-$i.tgz" -C /tmp "density-$i"
done
