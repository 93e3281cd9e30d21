# Issue 25, third round (docs/robustness.md): variants of the default's recipe (policies/gppo_airframe2_16robots.json)
# aimed at what it still misses (dense random crossings at latency 2 and on the delayed quadrotor; robots resting off
# dense goals), trained side by side, then a validation slice the benchmark does not report (48 robots, 4 seeds, swap
# and random, nominal / latency-2 / quadrotor-latency-1-gain-0.9), each variant's last checkpoint against the default
# (bare and with the fly-time shield) and ORCA. MODE=grid instead flies the robustness grid (the robustness job,
# five cells; GRID_CELLS) at 32 and 64 robots (20 seeds) and at 256 (SEEDS_256; GRID_SIZES) for the POLICIES given
# (GRID_SHIELDED: flyers that also fly with the fly-time shield).
#   Variants (VARIANTS picks some): a shield in the training loop (`train --shield`: the policy flies with its filter
#   wherever it flies), latency in every world (`--min-latency 1`), the goal-precision term (`--goal-precision`), and
#   `ft`: the default's own checkpoint continued to FT_UPDATES updates with the shield and the goal-precision term on
#   (its settings edited in the copy, then `train --resume`).
# A shield-trained checkpoint also gets a copy without its shield, runs/last/NAME-bare.msgpack, to fly it both ways.
# Results in $OUT (at most 8 files come back): versions.txt, train.log, validation.md/.json/.log, runs.tgz (the run
# folders, runs/last and the validation folders); MODE=grid: grid.md (both tables), grid.tgz, suite.log.
#   LIMIT (training, s; a run cut by it keeps its checkpoint), TOTAL (the call's deadline, s), EXTRA (flags added to
#   every new run: a local smoke test shrinks the runs), VAL_ROBOTS, VAL_SEEDS, VAL_CELLS (;-separated parts).
DEFAULT=${DEFAULT:-policies/gppo_airframe2_16robots.msgpack}  # the recipe this round started from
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
  [ft]="(the default's checkpoint, --shield --goal-precision 1, to FT_UPDATES)"
)
variants=${VARIANTS:-shield shieldprec shieldlat lat prec ft}

finetune() {  # the default's checkpoint, settings edited (shield, goal precision), continued with train --resume
  python3 - "$DEFAULT" runs/air3-ft <<'EOF'
import dataclasses, sys
from pathlib import Path
from swarm_sim.learn import checkpoint
blob, run = checkpoint.load(sys.argv[1]), Path(sys.argv[2])
run.mkdir(parents=True)
task = dataclasses.replace(blob["swarm"].task, goal_precision=1.0)
checkpoint.save(run / "checkpoint.msgpack", params=blob["params"], policy=blob["policy"],
                swarm=dataclasses.replace(blob["swarm"], task=task), train=dataclasses.replace(blob["train"], shield=True),
                opt_state=blob["opt_state"], update=blob["update"], key=blob["key"], meta={},  # its own best from here
                algorithm=blob["algorithm"], agent=blob["agent"])
EOF
  /usr/bin/time -f "process wall_s=%e peak_rss_kb=%M" timeout "$LIMIT" python3 -m swarm_sim.cli train --no-record \
    --resume runs/air3-ft --updates "${FT_UPDATES:-450}" > /tmp/air3-ft.log 2>&1
  echo "== air3-ft (exit $?)"; tail -c 3000 /tmp/air3-ft.log | tr '\r' '\n' | tail -n 12 > /tmp/trainlogs/air3-ft.log
  cp runs/air3-ft/summary.json /tmp/trainlogs/air3-ft.summary.json 2>/dev/null || true
}

if [ "${TRAIN:-1}" = 1 ]; then
  rm -rf runs/air3-* && mkdir -p /tmp/trainlogs
  specs=()
  for v in $variants; do [ "$v" = ft ] || specs+=("air3-$v ${base[*]} ${change[$v]} ${EXTRA:-}"); done
  [[ " $variants " == *" ft "* ]] && finetune &
  train_runs "${specs[@]}"
  wait
  [ -f /tmp/trainlogs/air3-ft.log ] && { echo "=== air3-ft: ${change[ft]}"; cat /tmp/trainlogs/air3-ft.*; } >> "$OUT/train.log"
fi
# The last checkpoint of each run under the variant's name (the suite labels a policy by its file's stem), and a copy of
# each shield-trained one without its shield: the same policy flown bare.
# shellcheck disable=SC2086  # the variants are a list
last_checkpoints air3 $variants
python3 - runs/last/air3-*.msgpack <<'EOF'
import dataclasses, sys
from pathlib import Path
from swarm_sim.learn import checkpoint
for name in sys.argv[1:]:
    blob = checkpoint.load(name)
    if blob["train"] is not None and blob["train"].shield and not name.endswith("-bare.msgpack"):
        bare = dataclasses.replace(blob["train"], shield=False)
        keep = {k: blob[k] for k in ("params", "policy", "swarm", "opt_state", "update", "key", "meta", "algorithm", "agent")}
        checkpoint.save(Path(name).with_name(Path(name).stem + "-bare.msgpack"), train=bare, **keep)
EOF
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
  fly "default-$i" "${parts[$i]}" --policies "$DEFAULT" --controllers orca --shielded gppo_airframe2_16robots
done
wait
merge_suites /tmp/val validation validation.log
cp -r /tmp/val runs/validation
tar czf "$OUT/runs.tgz" runs
echo "script wall_s=$SECONDS"
