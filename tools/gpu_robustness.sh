#!/usr/bin/env bash
# The robustness benchmark (`swarm-sim eval --suite robustness`) at the issue's sizes and seeds on one GPU, in one
# device call: the airframe cells the targets name, 20 seeds, the shipped airframe policy against ORCA (the learned
# rows without the shield, as the targets ask, and one shielded row). Results in $OUT: robustness.tgz (the suite's
# folder), report.md, suite.log, versions.txt. CELLS, ROBOTS, SEEDS, SCENARIOS, POLICIES (default: the suite's),
# SHIELDED (default: the suite's; none for no shielded rows) and LIMIT override the defaults.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
timeout "${LIMIT:-540}" python3 -m swarm_sim.cli eval --suite robustness \
  --robots "${ROBOTS:-32,64,256}" --flight-seeds "${SEEDS:-20}" --scenarios "${SCENARIOS:-swap,random,circle}" \
  --airframes "${CELLS:-nominal,latency-1,latency-2,quadrotor}" --controllers orca \
  ${POLICIES:+--policies "$POLICIES"} ${SHIELDED:+--shielded "$SHIELDED"} \
  --out /tmp/robustness --no-progress --compile-cache none > "$OUT/suite.log" 2>&1
echo "suite exit $?"; tail -n 3 "$OUT/suite.log"
[ -d /tmp/robustness ] && tar czf "$OUT/robustness.tgz" -C /tmp robustness && cp /tmp/robustness/report.md "$OUT/"
