# Issue 26's learned policy among obstacles (docs/obstacles.md): graph PPO variants of the velocity-only recipe
# (policies/gppo_closing_16robots.json: 16 robots, ORCA teacher, inverse channel, closing velocity) trained side by
# side among forests drawn per episode, the density rising 0 -> 0.05 -> 0.1 over the updates, sensing the nearest
# obstacles (or rays); then every variant's last checkpoint, go-to-goal, the reactive rule and ORCA through `eval
# --suite density --obstacles forest` and `--obstacles walls`, each flyer in two eval processes of its own, all at
# once, each within FLY_LIMIT and the call's deadline (TOTAL s after the job started).
#   VARIANTS="base pts8" trains only those; TRAIN=0 with runs.tgz carried flies only; EVAL=0 trains only (one
#   device call each: training takes LIMIT, the suites FLY_LIMIT).
#   LIMIT (each training, s; the trainer saves its checkpoint on SIGTERM, so a run cut short still flies), FLY_LIMIT
#   (each eval process, s); ROBOTS, WORLDS, UPDATES, HORIZON, EVAL_EPISODES resize the training, VAL_ROBOTS,
#   VAL_SEEDS, VAL_SCENARIOS and WALL_SCENARIOS the suites (a local CPU smoke test: NO_INSTALL=1 ROBOTS=4 WORLDS=2
#   UPDATES=2 HORIZON=8 EVAL_EPISODES=2 VAL_ROBOTS=4 VAL_SEEDS=1 VAL_SCENARIOS=circle WALL_SCENARIOS=circle).
# Results: $OUT/versions.txt, train.log (every run's log tail and summary), suite.log, forest.md and walls.md (every
# flyer's tables), runs.tgz (the run folders and each suite's results folder).

export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.15}
LIMIT=${LIMIT:-360}
recipe=(--algo gppo --reward per_robot --scenario density --robots "${ROBOTS:-16}" --k 6 --proximity inverse
        --closing-velocity --teacher orca --worlds "${WORLDS:-64}" --updates "${UPDATES:-200}" --horizon "${HORIZON:-100}"
        --eval-every 100 --eval-episodes "${EVAL_EPISODES:-50}" --obstacles forest --obstacle-curriculum 0,0.05,0.1)
# Default sensing among obstacles: the 4 nearest obstacles' surface points within 1.5 m. A variant's flags come after
# the recipe and win (argparse keeps the last).
declare -A change=(
  [base]=""                                                        # the recipe as it is
  [pts8]="--sensing-count 8 --sensing-range 2.5"                   # more obstacles, seen from farther
  [rays]="--sensing rays --sensing-count 16 --sensing-range 2.5"   # 16 range rays instead of points
  [teach07]="--teacher-share 0.7 --updates ${UPDATES:-300}"        # ORCA's labels for longer
)
variants=${VARIANTS:-base pts8 rays teach07}
if [ "${TRAIN:-1}" = 1 ]; then
  specs=()
  for v in $variants; do specs+=("obst-$v ${recipe[*]} ${change[$v]}"); done
  train_runs "${specs[@]}"
fi
[ "${EVAL:-1}" = 1 ] || { echo "script wall_s=$SECONDS"; return 0; }
# The last checkpoint of each run (best.msgpack picks by success in the 10 s training horizon), under the variant's
# name: the suite labels a policy by its file's stem.
rm -rf /tmp/suites runs/suites && mkdir -p runs/last /tmp/suites  # a warm machine keeps the last call's folders
# shellcheck disable=SC2086  # the variants are a list
last_checkpoints obst $variants
fly_limit=$(flight_limit 565 300)
echo "suites: ${#flyers[@]} variants and the classical controllers, ${fly_limit} s"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${VAL_MEM_FRACTION:-0.05}  # two processes a flyer at once
suites() {  # name, then the suite's flyer flags: the forest and the walls suite, a process each
  local name=$1 layout scenarios; shift
  for layout in forest walls; do
    scenarios=${VAL_SCENARIOS:-swap,random,circle}; [ "$layout" = walls ] && scenarios=${WALL_SCENARIOS:-arrowhead,circle}
    /usr/bin/time -f "$name-$layout wall_s=%e" timeout "$fly_limit" python3 -m swarm_sim.cli eval --suite density \
      --obstacles "$layout" --robots "${VAL_ROBOTS:-16,64}" --flight-seeds "${VAL_SEEDS:-5}" --scenarios "$scenarios" \
      --out "/tmp/suites/$name-$layout" --no-progress --compile-cache none "$@" > "/tmp/suites/$name-$layout.log" 2>&1 &
  done
  wait
}
for f in "${flyers[@]}"; do suites "$(basename "$f" .msgpack)" --policies "$f" --controllers none & done
suites classical --controllers goto,reactive,orca &
wait
tail -n 3 /tmp/suites/*.log > "$OUT/suite.log"
for layout in forest walls; do  # every flyer's tables of one layout, one after the other
  for d in /tmp/suites/*-"$layout"; do
    [ -f "$d/report.md" ] && { echo "## ${d##*/}"; grep -E "^(###|\|)" "$d/report.md" | grep -v "^### The best"; }
  done > "$OUT/$layout.md"
done
cat "$OUT/forest.md" "$OUT/walls.md"
cp -r /tmp/suites runs/suites
tar czf "$OUT/runs.tgz" runs
echo "script wall_s=$SECONDS"
