#!/usr/bin/env bash
# The robustness benchmark (`swarm-sim eval --suite robustness`) at the issue's sizes and seeds on one GPU, in one
# device call: the airframe cells the targets name, 20 seeds, the shipped airframe policy against ORCA (the learned
# rows without the shield, as the targets ask, and one shielded row). One eval process per cell, all at once, each
# within LIMIT, so a cell that runs out of time loses only itself. Results in $OUT: robustness.tgz (every cell's
# results folder and log), robustness.json and robustness.md (tools/validation_table.py's merge and table),
# suite.log (each process's last lines), versions.txt. CELLS, ROBOTS, SEEDS, SCENARIOS, POLICIES (default: the
# suite's), SHIELDED (default: the suite's; none for no shielded rows), LIMIT and MEM_FRACTION override the defaults.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt
[ -f CODE_VERSION ] && cat CODE_VERSION >> "$OUT/versions.txt"
IFS=',' read -ra cells <<< "${CELLS:-nominal,latency-1,latency-2,quadrotor}"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-$(python3 -c "print(round(0.8 / ${#cells[@]}, 3))")}
rm -rf /tmp/robustness && mkdir -p /tmp/robustness  # a warm machine keeps the last call's folders
for cell in "${cells[@]}"; do
  # shellcheck disable=SC2086  # the optional flags are lists
  /usr/bin/time -f "$cell wall_s=%e" timeout "${LIMIT:-540}" python3 -m swarm_sim.cli eval --suite robustness \
    --robots "${ROBOTS:-32,64,256}" --flight-seeds "${SEEDS:-20}" --scenarios "${SCENARIOS:-swap,random,circle}" \
    --airframes "$cell" --controllers orca \
    ${POLICIES:+--policies "$POLICIES"} ${SHIELDED:+--shielded "$SHIELDED"} \
    --out "/tmp/robustness/$cell" --no-progress --compile-cache none > "/tmp/robustness/$cell.log" 2>&1 &
done
wait
tail -n 3 /tmp/robustness/*.log > "$OUT/suite.log"; cat "$OUT/suite.log"
python3 tools/validation_table.py /tmp/robustness/*/results.json --out "$OUT/robustness.json" > "$OUT/robustness.md"
cat "$OUT/robustness.md"
tar czf "$OUT/robustness.tgz" -C /tmp robustness
