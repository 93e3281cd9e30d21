# What the quadrotor mode costs against the velocity mode on one GPU (docs/quadrotor.md): `swarm-sim bench` of MJX
# at 11 and 1,001 robots for each physics mode, nothing else on the card. BENCH_S bounds each (default 60 s).
# Results: $OUT/bench-velocity.json, bench-quadrotor.json and their .err.

for dyn in velocity quadrotor; do
  timeout "${BENCH_S:-60}" python3 -m swarm_sim.cli bench --robots 11,1001 --engines mjx --dynamics "$dyn" --json \
    > "$OUT/bench-$dyn.json" 2> "$OUT/bench-$dyn.err"; echo "bench $dyn exit $?"; cat "$OUT/bench-$dyn.json"
done
