# The full `swarm-sim eval` matrix (docs/results.md) over device calls of under 10 minutes each. The README's training
# runs came from three PART=train/all calls. Every part first unpacks .results/runs.tgz if it was carried (where the
# device tool leaves an earlier call's files): runs trained by an earlier call are reused.
#   PART=train  : 8 `--shard i/8` processes share the GPU and train the matrix's runs; $OUT/runs.tgz holds them
#   PART=finish : `--resume` trains any run still missing, flies the transfer matrix and writes the report;
#                 $OUT/results.tgz holds the results folder
#   PART=all    : both in one call (training limited to LIMIT s, default 500, the rest to FINISH_LIMIT s)
# EXTRA holds extra eval flags (the same in both parts: the runs' settings are checked on --resume).

R=results-gpu
ARGS="--out $R --no-progress --compile-cache /tmp/jaxcache ${EXTRA:-}"
LIMIT=${LIMIT:-500}
[ -f .results/runs.tgz ] && tar xzf .results/runs.tgz  # runs trained by an earlier call: reused
if [ "${PART:-train}" != finish ]; then
  export XLA_PYTHON_CLIENT_MEM_FRACTION=0.11
  for i in 0 1 2 3 4 5 6 7; do
    # shellcheck disable=SC2086  # ARGS is a list of flags
    timeout "$LIMIT" python3 -m swarm_sim.cli eval $ARGS --shard $i/8 > "/tmp/shard$i.log" 2>&1 &
  done
  wait
  for i in 0 1 2 3 4 5 6 7; do echo "== shard $i"; tail -n 5 "/tmp/shard$i.log"; done | tee "$OUT/shards.log"
  tar czf "$OUT/runs.tgz" $R
fi
# shellcheck disable=SC2086
want=$(python3 -c "import sys; from swarm_sim import cli; from swarm_sim.cli.eval_flags import eval_request; from swarm_sim.experiments import matrix as e; a = cli.build_parser().parse_args(['eval', *sys.argv[1:]]); print(len(e.training_runs(eval_request(a).matrix())))" $ARGS)
have=$(ls $R/runs/*/record.json 2>/dev/null | wc -l)
echo "runs finished: $have of $want"
if [ "${PART:-train}" = finish ] || { [ "${PART:-train}" = all ] && [ "$have" = "$want" ]; }; then
  unset XLA_PYTHON_CLIENT_MEM_FRACTION
  # shellcheck disable=SC2086
  timeout "${FINISH_LIMIT:-$LIMIT}" python3 -m swarm_sim.cli eval ${ARGS/--no-progress/} --resume 2>&1 | tee "$OUT/finish.log"
  tar czf "$OUT/results.tgz" $R
fi
