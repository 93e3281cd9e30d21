# The robustness benchmark (`swarm-sim eval --suite robustness`) at the issue's sizes and seeds (docs/robustness.md):
# the airframe cells the targets name, 20 seeds, the suite's learned policies against ORCA. One eval process per cell,
# all at once, each within LIMIT (default 540 s), so a cell that runs out of time loses only itself. CELLS (comma-
# separated), ROBOTS, SEEDS, SCENARIOS, POLICIES (default: the suite's), SHIELDED (default: the suite's; none for no
# shielded rows) and MEM_FRACTION (default: 0.8 shared by the cells) override the defaults. Results:
# $OUT/robustness.tgz (every cell's results folder and log), robustness.json and robustness.md
# (tools/measure/validation_table.py's merge and table), suite.log (each process's last lines), versions.txt.

IFS=',' read -ra cells <<< "${CELLS:-nominal,latency-1,latency-2,quadrotor}"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-$(python3 -c "print(round(0.8 / ${#cells[@]}, 3))")}
rm -rf /tmp/robustness && mkdir -p /tmp/robustness  # a warm machine keeps the last call's folders
for cell in "${cells[@]}"; do
  # shellcheck disable=SC2086  # the optional flags are lists
  robustness_eval /tmp/robustness "$cell" "${LIMIT:-540}" --robots "${ROBOTS:-32,64,256}" --flight-seeds "${SEEDS:-20}" \
    --scenarios "${SCENARIOS:-swap,random,circle}" --airframes "$cell" --controllers orca \
    ${POLICIES:+--policies "$POLICIES"} ${SHIELDED:+--shielded "$SHIELDED"}
done
wait
merge_suites /tmp/robustness robustness suite.log
tar czf "$OUT/robustness.tgz" -C /tmp robustness
