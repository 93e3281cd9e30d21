# Issue 25, third round (docs/robustness.md): variants of the default's recipe (policies/gppo_airframe2_16robots.json)
# aimed at what it still misses (dense random crossings at latency 2 and on the delayed quadrotor; robots resting off
# dense goals), trained side by side, then a validation slice the benchmark does not report (48 robots, 4 seeds, swap
# and random, nominal / latency-2 / quadrotor-latency-1-gain-0.9), each variant's last checkpoint against the default
# (bare and with the fly-time shield) and ORCA. MODE=grid instead flies the robustness grid (the robustness job,
# five cells; GRID_CELLS) at 32 and 64 robots (20 seeds) and at 256 (SEEDS_256; GRID_SIZES) for the POLICIES given
# (GRID_SHIELDED: flyers that also fly with the fly-time shield).
#   Variants (VARIANTS picks some): a shield in the training loop (`train --shield`: the policy flies with its filter
#   wherever it flies), latency in every world (`--min-latency 1`), the goal-precision term (`--goal-precision`),
#   the barrier loss (`--barrier-coef`: the shield's constraints as a loss, for a policy safe without it), and the
#   fine-tunes `ft` (DEFAULT continued with the shield and the goal-precision term on), `ftbar` (the shipped
#   policies/gppo_airframe3_16robots continued bare with the barrier loss), each to FT_UPDATES updates, and `ftb03`,
#   `ftb1`, `ftb03w`, `ftb03p`, `ftb1p` (airframe2 continued FT_MORE updates with a light barrier loss; `p`:
#   delay-aware, `--barrier-predict`); each fine-tune's settings are edited in its copy, then `train --resume`. ROUND names the runs (ROUND-VARIANT; air3 for the third round, air4
#   for the barrier round: `ROUND=air4 VARIANTS="bar3 bar10 ..." DEFAULT=policies/gppo_airframe3_16robots.msgpack`).
# A shield-trained checkpoint also gets a copy without its shield, runs/last/NAME-bare.msgpack, to fly it both ways.
# Results in $OUT (at most 8 files come back): versions.txt, train.log, validation.md/.json/.log, runs.tgz (the run
# folders, runs/last and the validation folders); MODE=grid: grid.md (both tables), grid.tgz, suite.log.
#   LIMIT (training, s; a run cut by it keeps its checkpoint), TOTAL (the call's deadline, s), EXTRA (flags added to
#   every new run: a local smoke test shrinks the runs), VAL_ROBOTS, VAL_SEEDS, VAL_CELLS (;-separated parts).
DEFAULT=${DEFAULT:-policies/gppo_airframe2_16robots.msgpack}  # the recipe this round started from
ROUND=${ROUND:-air3}
CELLS5=nominal,latency-1,latency-2,quadrotor,quadrotor-latency-1-gain-0.9
mkdir -p runs/last  # MODE=grid flies the checkpoints of the training call (its runs.tgz, carried, unpacked by run.sh)

if [ "${MODE:-train}" = grid ]; then
  rm -rf /tmp/grid && mkdir -p /tmp/grid
  all_out=$OUT
  IFS=';' read -ra sizes <<< "${GRID_SIZES:-32,64 20;256 ${SEEDS_256:-6}}"  # robots and seeds of each grid
  for size in "${sizes[@]}"; do
    # shellcheck disable=SC2086
    set -- $size
    mkdir -p "/tmp/grid/$1"
    OUT=/tmp/grid/$1 CELLS=${GRID_CELLS:-$CELLS5} ROBOTS=$1 SEEDS=$2 SHIELDED=${GRID_SHIELDED:-none} LIMIT=${GRID_LIMIT:-250}
    source "$here/jobs/robustness.sh" > "/tmp/grid/$1.out" 2>&1
  done
  OUT=$all_out
  for d in /tmp/grid/*/; do echo "## $(basename "$d")"; cat "$d/robustness.md"; echo; done > "$OUT/grid.md"
  cat /tmp/grid/*/suite.log > "$OUT/suite.log"
  tar czf "$OUT/grid.tgz" -C /tmp grid
  cat "$OUT/grid.md"; echo "script wall_s=$SECONDS"; return 0
fi

export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.12}
LIMIT=${LIMIT:-330}
# The default's recipe, flag for flag (evaluating every 100 updates); a variant's flags come after it and win.
base=(--algo gppo --reward per_robot --scenario density --robots 16 --k 6 --proximity inverse --closing-velocity
      --teacher orca --worlds 64 --updates 300 --eval-every 100 --eval-episodes 50
      --latency 2 --randomise-lag 0.05,0.3 --randomise-gain 0.8,1.1 --second-order-share 0.3 --pos-noise 0.01
      --vel-noise 0.02 --command-history 3 --quadrotor-share 0.4 --settle-penalty 0.5 --odd
      --area-per-robot 3 --teacher-share 0.6 --collision-penalty 10)
declare -A change=(
  [shield]="--shield"                                                         # the filter in the loop
  [shieldprec]="--shield --goal-precision 1"                                  # and rest on the goal itself
  [shieldlat]="--shield --min-latency 1 --goal-precision 1"                   # and a delay in every world
  [lat]="--min-latency 1 --quadrotor-share 0.5"                               # no shield: delay everywhere
  [prec]="--goal-precision 1 --seed 1"                                        # no shield: a second seed, precision
  [bar1]="--goal-precision 1 --barrier-coef 1"                                # no shield: its constraints as a loss
  [bar3]="--goal-precision 1 --barrier-coef 3"                                # weighed more
  [bar10]="--goal-precision 1 --barrier-coef 10"                              # weighed more
  [bar10w]="--goal-precision 1 --barrier-coef 10 --barrier-margin 0.4 --barrier-lookahead 0.8"  # and braking sooner
  [bar10lat]="--goal-precision 1 --barrier-coef 10 --min-latency 1"           # and a delay in every world
  [shieldbar]="--shield --goal-precision 1 --barrier-coef 10"                 # the filter in the loop and the loss
)
# The fine-tunes: the checkpoint continued, and what its copy changes (JSON: train, task and agent fields).
# ftb03, ftb1, ftb03w, ftb03p, ftb1p: the bare-trained airframe2 continued with a light barrier loss (the CPU's best
# fine-tunes, docs/results/2026-12-20-barrier-cpu), FT_MORE updates past its 300.
air2=policies/gppo_airframe2_16robots.msgpack
declare -A tune_from=([ft]="$DEFAULT" [ftbar]=policies/gppo_airframe3_16robots.msgpack [ftb03]=$air2 [ftb1]=$air2
                      [ftb03w]=$air2 [ftb03p]=$air2 [ftb1p]=$air2)
declare -A tune_edit=(
  [ft]='{"train": {"shield": true}, "task": {"goal_precision": 1.0}, "agent": {}}'
  [ftbar]='{"train": {"shield": false}, "task": {}, "agent": {"barrier_coef": 3.0}}'
  [ftb03]='{"train": {}, "task": {}, "agent": {"barrier_coef": 0.3}}'
  [ftb1]='{"train": {}, "task": {}, "agent": {"barrier_coef": 1.0}}'
  [ftb03w]='{"train": {}, "task": {}, "agent": {"barrier_coef": 0.3, "barrier_margin": 0.4, "barrier_lookahead": 0.8}}'
  [ftb03p]='{"train": {}, "task": {}, "agent": {"barrier_coef": 0.3, "barrier_predict": true}}'
  [ftb1p]='{"train": {}, "task": {}, "agent": {"barrier_coef": 1.0, "barrier_predict": true}}'
)
declare -A tune_updates=()
for v in ftb03 ftb1 ftb03w ftb03p ftb1p; do tune_updates[$v]=$((300 + ${FT_MORE:-150})); done
variants=${VARIANTS:-shield shieldprec shieldlat lat prec ft}

finetune() {  # VARIANT: its checkpoint's copy, settings edited, continued to FT_UPDATES with train --resume
  local v=$1
  python3 "$here/edit_checkpoint.py" "${tune_from[$v]}" "runs/$ROUND-$v/checkpoint.msgpack" "${tune_edit[$v]}"
  /usr/bin/time -f "process wall_s=%e peak_rss_kb=%M" timeout "$LIMIT" python3 -m swarm_sim.cli train --no-record \
    --resume "runs/$ROUND-$v" --updates "${tune_updates[$v]:-${FT_UPDATES:-450}}" > "/tmp/$ROUND-$v.log" 2>&1
  echo "== $ROUND-$v (exit $?)"; tail -c 3000 "/tmp/$ROUND-$v.log" | tr '\r' '\n' | tail -n 12 > "/tmp/trainlogs/$ROUND-$v.log"
  cp "runs/$ROUND-$v/summary.json" "/tmp/trainlogs/$ROUND-$v.summary.json" 2>/dev/null || true
}

if [ "${TRAIN:-1}" = 1 ]; then
  rm -rf "runs/$ROUND-"* && mkdir -p /tmp/trainlogs
  specs=() tunes=()
  for v in $variants; do
    if [ -n "${tune_from[$v]:-}" ]; then tunes+=("$v"); finetune "$v" & else specs+=("$ROUND-$v ${base[*]} ${change[$v]} ${EXTRA:-}"); fi
  done
  train_runs "${specs[@]}"
  wait
  for v in "${tunes[@]}"; do
    { echo "=== $ROUND-$v: ${tune_from[$v]} ${tune_edit[$v]}"; cat "/tmp/trainlogs/$ROUND-$v".*; } >> "$OUT/train.log"
  done
fi
# The last checkpoint of each run under the variant's name (the suite labels a policy by its file's stem), the default
# beside them, and a copy of each shield-trained one without its shield: the same policy flown bare.
# shellcheck disable=SC2086  # the variants are a list
last_checkpoints "$ROUND" $variants
cp "$DEFAULT" runs/last/
python3 "$here/edit_checkpoint.py" --bare runs/last/*.msgpack
for f in runs/last/*-bare.msgpack; do [ -f "$f" ] && flyers+=("$f"); done  # the suite flies a shield-trained file with it
tar czf "$OUT/runs.tgz" runs  # the checkpoints come back even if the validation runs out of time
rm -rf /tmp/val runs/validation && mkdir -p /tmp/val
fly_limit=$(flight_limit 560 240)
echo "validation: ${#flyers[@]} variants, the default (bare and shielded) and ORCA, ${fly_limit} s"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${VAL_MEM_FRACTION:-0.08}
fly() {  # name, cells, then the suite's flyer flags: one validation process
  local name=$1 cells=$2; shift 2
  robustness_eval /tmp/val "$name" "$fly_limit" --robots "${VAL_ROBOTS:-48}" --flight-seeds "${VAL_SEEDS:-4}" \
    --scenarios swap,random --airframes "$cells" "$@"
}
cells=${VAL_CELLS:-nominal,latency-2;quadrotor-latency-1-gain-0.9}
for f in "${flyers[@]}"; do fly "$(basename "$f" .msgpack)" "${cells//;/,}" --policies "$f" --controllers none --shielded none; done
IFS=';' read -ra parts <<< "$cells"
for i in "${!parts[@]}"; do
  fly "default-$i" "${parts[$i]}" --policies "$DEFAULT" --controllers orca --shielded "$(basename "$DEFAULT" .msgpack)"
done
wait
merge_suites /tmp/val validation validation.log
cp -r /tmp/val runs/validation
tar czf "$OUT/runs.tgz" runs
echo "script wall_s=$SECONDS"
