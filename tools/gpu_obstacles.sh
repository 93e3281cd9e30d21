#!/usr/bin/env bash
# Issue 26's learned policy among obstacles on one GPU in one device call (device tool): graph PPO variants of the
# default-before recipe (policies/gppo_closing_16robots.json: 16 robots, ORCA teacher, inverse channel, closing
# velocity) trained side by side among forests drawn per episode, the density rising 0 -> 0.05 -> 0.1 over the
# updates, sensing the nearest obstacles (or rays); then every variant's last checkpoint, ORCA, the reactive rule and
# go-to-goal through `eval --suite density --obstacles forest` (and walls), each flyer in an eval process of its own,
# all at once, each within FLY_LIMIT and the call's deadline (TOTAL s after this script started).
# Results in $OUT (at most 8 files come back): versions.txt, train.log (every run's log tail and summary), suite.log,
# forest.md / walls.md (the suites' tables), runs.tgz (the run folders and each suite's results folder).
#   VARIANTS="base pts8" trains only those; TRAIN=0 with runs.tgz carried flies only; EVAL=0 trains only.
#   LIMIT (each training, s; the trainer saves its checkpoint on SIGTERM, so a run cut short still flies), FLY_LIMIT
#   (each eval process, s); ROBOTS, WORLDS, UPDATES, HORIZON, EVAL_EPISODES resize the training, VAL_ROBOTS,
#   VAL_SEEDS, VAL_SCENARIOS, WALL_SCENARIOS the suites (a local CPU smoke test: tools/gpu_obstacles.sh with
#   NO_INSTALL=1 ROBOTS=4 WORLDS=2 UPDATES=2 HORIZON=8 EVAL_EPISODES=2 VAL_ROBOTS=4 VAL_SEEDS=1 VAL_SCENARIOS=circle
#   WALL_SCENARIOS=circle VARIANTS="base rays").
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
[ -f CODE_VERSION ] && cat CODE_VERSION >> "$OUT/versions.txt"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.15}
LIMIT=${LIMIT:-360}
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz
recipe=(--algo gppo --reward per_robot --scenario density --robots "${ROBOTS:-16}" --k 6 --proximity inverse
        --closing-velocity --teacher orca --worlds "${WORLDS:-64}" --updates "${UPDATES:-200}" --horizon "${HORIZON:-100}"
        --eval-every 100 --eval-episodes "${EVAL_EPISODES:-50}" --obstacles forest --obstacle-curriculum 0,0.05,0.1)
# Default sensing (--obstacles forest): the 4 nearest obstacles' surface points within 1.5 m. A variant's flags come
# after the recipe and win (argparse keeps the last).
declare -A change=(
  [base]=""                                                        # the recipe as it is
  [pts8]="--sensing-count 8 --sensing-range 2.5"                   # more obstacles, seen from farther
  [rays]="--sensing rays --sensing-count 16 --sensing-range 2.5"   # 16 range rays instead of points
  [teach07]="--teacher-share 0.7 --updates ${UPDATES:-300}"        # ORCA's labels for longer
)
variants=${VARIANTS:-base pts8 rays teach07}
if [ "${TRAIN:-1}" = 1 ]; then
  for v in $variants; do
    # shellcheck disable=SC2086  # a variant's change is a list of flags
    LOG_DIR=/tmp/trainlogs gpu_train "obst-$v" "${recipe[@]}" ${change[$v]} &
  done
  wait
  { for v in $variants; do echo "=== obst-$v: ${change[$v]}"; cat "/tmp/trainlogs/obst-$v.log" \
      "/tmp/trainlogs/obst-$v.summary.json" 2>/dev/null; echo; tail -n 1 "runs/obst-$v/metrics.jsonl" 2>/dev/null; done
  } > "$OUT/train.log"
  tar czf "$OUT/runs.tgz" runs  # the checkpoints come back even if the suites run out of time
fi
[ "${EVAL:-1}" = 1 ] || { echo "script wall_s=$SECONDS"; exit 0; }
# The last checkpoint of each run (best.msgpack picks by success in the 10 s training horizon), under the variant's
# name: the suite labels a policy by its file's stem.
rm -rf /tmp/suites runs/suites && mkdir -p runs/last /tmp/suites  # a warm machine keeps the last call's folders
flyers=()
for v in $variants; do
  cp "runs/obst-$v/checkpoint.msgpack" "runs/last/obst-$v.msgpack" 2>/dev/null && flyers+=("runs/last/obst-$v.msgpack")
done
fly_limit=$(( ${TOTAL:-565} - SECONDS - 25 )); fly_limit=$(( fly_limit < ${FLY_LIMIT:-300} ? fly_limit : ${FLY_LIMIT:-300} ))
echo "suites: ${#flyers[@]} variants and the classical controllers, ${fly_limit} s"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${VAL_MEM_FRACTION:-0.05}  # two processes a flyer at once
suite() {  # name, then the suite's flyer flags: a forest and a walls suite, each in a process of its own
  local name=$1; shift
  /usr/bin/time -f "$name-forest wall_s=%e" timeout "$fly_limit" python3 -m swarm_sim.cli eval --suite density \
    --obstacles forest --robots "${VAL_ROBOTS:-16,64}" --flight-seeds "${VAL_SEEDS:-5}" \
    --scenarios "${VAL_SCENARIOS:-swap,random,circle}" --out "/tmp/suites/$name-forest" --no-progress \
    --compile-cache none "$@" > "/tmp/suites/$name-forest.log" 2>&1 &
  /usr/bin/time -f "$name-walls wall_s=%e" timeout "$fly_limit" python3 -m swarm_sim.cli eval --suite density \
    --obstacles walls --robots "${VAL_ROBOTS:-16,64}" --flight-seeds "${VAL_SEEDS:-5}" \
    --scenarios "${WALL_SCENARIOS:-arrowhead,circle}" --out "/tmp/suites/$name-walls" --no-progress \
    --compile-cache none "$@" > "/tmp/suites/$name-walls.log" 2>&1 &
  wait
}
for f in "${flyers[@]}"; do suite "$(basename "$f" .msgpack)" --policies "$f" --controllers none & done
suite classical --controllers goto,reactive,orca &
wait
tail -n 3 /tmp/suites/*.log > "$OUT/suite.log"
for layout in forest walls; do  # every flyer's tables of one layout, one after the other
  for d in /tmp/suites/*-"$layout"; do [ -f "$d/report.md" ] && { echo "## ${d##*/}"; grep -E "^(###|\|)" "$d/report.md"; }; done \
    > "$OUT/$layout.md"
done
cat "$OUT/forest.md" "$OUT/walls.md"
cp -r /tmp/suites runs/suites
tar czf "$OUT/runs.tgz" runs
echo "script wall_s=$SECONDS"
