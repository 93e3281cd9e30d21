# Airframe-robust graph PPO (docs/robustness.md): variants of the shipped recipe (policies/gppo_airframe_16robots.json)
# trained side by side on randomised airframes, then a validation slice aimed at where the shipped policy still
# collides (64-robot random crossings under latency and on the quadrotor; swaps for what must not regress): 64 robots,
# 3 seeds, five cells, each variant's last checkpoint against the shipped policy and ORCA. Each flyer flies the
# velocity cells and the quadrotor cells in two `eval` processes of its own, all at once, each within FLY_LIMIT and
# the call's deadline (TOTAL), so one that runs out loses only itself.
#   VARIANTS="dense3 teach08" trains only those; TRAIN=0 with runs.tgz carried validates only.
#   LIMIT (training, s; the trainer saves its checkpoint on SIGTERM, so a run cut short still flies), FLY_LIMIT (each
#   validation process, s); VAL_ROBOTS, VAL_SEEDS and VAL_CELLS (;-separated parts) resize the slice (a local smoke
#   test: 8, 1, nominal).
# Results: $OUT/versions.txt, train.log (every run's log tail and summary), validation.json
# (tools/measure/validation_table.py's merge), validation.md (its table), validation.log, runs.tgz (the run folders
# and each flyer's results folder).

export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.1}
LIMIT=${LIMIT:-330}
SHIPPED=policies/gppo_airframe_16robots.msgpack
# The shipped recipe, flag for flag but evaluating every 100 updates, not 25 (evaluations train nothing); a variant's
# flags come after it and win (argparse keeps the last).
shipped=(--algo gppo --reward per_robot --scenario density --robots 16 --k 6 --proximity inverse --closing-velocity
         --teacher orca --worlds 64 --updates 200 --eval-every 100 --eval-episodes 50
         --latency 2 --randomise-lag 0.05,0.3 --randomise-gain 0.8,1.1 --second-order-share 0.3 --pos-noise 0.01
         --vel-noise 0.02 --command-history 3 --quadrotor-share 0.25 --settle-penalty 0.5 --odd)
# Shipped: 4 m^2 per robot, swap share 0.5, teacher over 40% of 200 updates, quadrotor share 0.25, penalty 5.
declare -A change=(
  [dense3]="--area-per-robot 3 --updates 300"                                     # denser crowds
  [dense25]="--area-per-robot 2.5 --teacher-share 0.6 --updates 300"              # denser still, longer teacher
  [teach08]="--teacher-share 0.8 --updates 400"                                   # a long ORCA phase, more updates
  [quad05]="--quadrotor-share 0.5 --teacher-share 0.6 --updates 300"              # half the worlds quadrotors
  [dense3pen]="--area-per-robot 3 --quadrotor-share 0.4 --teacher-share 0.6 --collision-penalty 10 --updates 300"
  [dense3rand]="--area-per-robot 3 --swap-fraction 0.25 --quadrotor-share 0.4 --teacher-share 0.7 --updates 400"
)
variants=${VARIANTS:-dense3 dense25 teach08 quad05 dense3pen dense3rand}
if [ "${TRAIN:-1}" = 1 ]; then
  specs=()
  for v in $variants; do specs+=("air-$v ${shipped[*]} ${change[$v]}"); done
  train_runs "${specs[@]}"
fi
# The last checkpoint of each run (what shipped; best.msgpack picks by 16-robot success in the 10 s training horizon),
# under the variant's name: the suite labels a policy by its file's stem.
rm -rf /tmp/val runs/validation && mkdir -p runs/last /tmp/val  # a warm machine keeps the last call's folders
# shellcheck disable=SC2086  # the variants are a list
last_checkpoints air $variants
# Each validation process ends by FLY_LIMIT and by the call's deadline (TOTAL s after this script started).
fly_limit=$(flight_limit 565 260)
echo "validation: ${#flyers[@]} variants, the shipped policy and ORCA, ${fly_limit} s"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${VAL_MEM_FRACTION:-0.05}  # two processes a flyer at once
cells=${VAL_CELLS:-nominal,latency-1,latency-2;quadrotor,quadrotor-latency-1-gain-0.9}  # ;-separated parts
fly() {  # name, then the suite's flyer flags: one validation process per part of the cells
  local name=$1 part=0 group; shift
  IFS=';' read -ra groups <<< "$cells"
  for group in "${groups[@]}"; do
    part=$((part + 1))
    robustness_eval /tmp/val "$name-$part" "$fly_limit" --robots "${VAL_ROBOTS:-64}" --flight-seeds "${VAL_SEEDS:-3}" \
      --scenarios swap,random --shielded none --airframes "$group" "$@"
  done
  wait
}
for f in "${flyers[@]}"; do fly "$(basename "$f" .msgpack)" --policies "$f" --controllers none & done
fly shipped --policies "$SHIPPED" --controllers orca &  # the baseline first, then ORCA, in one process a part
wait
merge_suites /tmp/val validation validation.log
cp -r /tmp/val runs/validation
tar czf "$OUT/runs.tgz" runs
echo "script wall_s=$SECONDS"
