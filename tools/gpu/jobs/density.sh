# The density benchmark (`swarm-sim eval --suite density`) in parts, each writing its own results folder within its own
# time limit, so a part that runs out of time loses only itself. POLICIES: the learned policies (default: the suite's;
# carry run folders to fly them). PARTS: ;-separated suite flags, one part each (default: 256 robots, 20 seeds, every
# scenario; then 1,024 robots, 4 seeds, swap and random). LIMITS: seconds per part, space-separated (default 330 230).
# Results: $OUT/density-<i>.tgz (part i's results folder), suite-<i>.log.

PARTS=${PARTS:-"--robots 256 --flight-seeds 20 --controllers goto,reactive,orca;--robots 1024 --flight-seeds 4 --scenarios random,swap --controllers reactive,orca"}
read -ra limits <<< "${LIMITS:-330 230}"
IFS=';' read -ra parts <<< "$PARTS"
rm -rf /tmp/density-*  # a warm machine keeps the last call's folders
for i in "${!parts[@]}"; do
  # shellcheck disable=SC2086  # a part is a list of flags
  /usr/bin/time -f "part $i wall_s=%e" timeout "${limits[$i]:-300}" python3 -m swarm_sim.cli eval --suite density \
    ${POLICIES:+--policies "$POLICIES"} ${parts[$i]} --out "/tmp/density-$i" --no-progress --compile-cache none \
    > "$OUT/suite-$i.log" 2>&1
  echo "part $i (${parts[$i]}) exit $?"; tail -n 4 "$OUT/suite-$i.log"
  [ -d "/tmp/density-$i" ] && tar czf "$OUT/density-$i.tgz" -C /tmp "density-$i"
done
