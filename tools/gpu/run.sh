#!/usr/bin/env bash
# The one entry point for GPU work through the device tool (carry [".whl"]: the Python 3.12 wheels env.sh installs).
#   bash tools/gpu/run.sh JOB [KEY=VALUE ...] [ARGS ...]
#   bash tools/gpu/run.sh help                 # every job with the settings it reads
# Leading KEY=VALUE arguments are exported before the job runs, so `bash tools/gpu/run.sh robustness CELLS=nominal`
# and `CELLS=nominal bash tools/gpu/run.sh robustness` are the same call. Every job first sources env.sh (the wheels,
# OUT, PYTHONPATH, $OUT/versions.txt, gpu_train), appends a carried CODE_VERSION to versions.txt and unpacks a
# carried runs.tgz (an earlier call's run folders) into runs/. A job is jobs/JOB.sh; its header says what it runs.
# The device returns at most 8 files from $OUT: every job bundles its logs and folders into a few files.
here=$(cd "$(dirname "$0")" && pwd)
job=${1:-help}
shift $(( $# > 0 ? 1 : 0 ))
if [ "$job" = help ] || [ "$job" = -h ] || [ "$job" = --help ] || [ ! -f "$here/jobs/$job.sh" ]; then
  [ "$job" = help ] || [ "$job" = -h ] || [ "$job" = --help ] || { echo "unknown job '$job': pick one below" >&2; status=2; }
  header() { awk -v skip="$2" 'NR > skip && !/^#/ {exit} NR > skip {sub(/^# ?/, "'"$3"'"); print}' "$1"; }
  header "$0" 1 ""  # this file's comment after the shebang, then each job's first comment block
  for f in "$here"/jobs/*.sh; do echo; echo "$(basename "$f" .sh):"; header "$f" 0 "  "; done
  exit "${status:-0}"
fi
while [ $# -gt 0 ] && [[ $1 =~ ^[A-Z_][A-Z0-9_]*= ]]; do export "${1?}"; shift; done
source "$here/env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
[ -f CODE_VERSION ] && cat CODE_VERSION >> "$OUT/versions.txt"
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz  # run folders an earlier call trained: fly or resume without training again

train_runs() {  # "NAME FLAGS..." per argument: every run trained at once (gpu_train, within LIMIT s each); their log
  # tails, summaries and last metrics rows in $OUT/train.log, the run folders in $OUT/runs.tgz
  local spec name
  for spec in "$@"; do
    # shellcheck disable=SC2086  # a spec is a name, then a list of flags
    LOG_DIR=/tmp/trainlogs gpu_train $spec &
  done
  wait
  for spec in "$@"; do
    name=${spec%% *}
    echo "=== $spec"; cat "/tmp/trainlogs/$name.log" "/tmp/trainlogs/$name.summary.json" 2>/dev/null
    echo; tail -n 1 "runs/$name/metrics.jsonl" 2>/dev/null
  done > "$OUT/train.log"
  tar czf "$OUT/runs.tgz" runs  # the checkpoints come back even if what follows runs out of time
}

last_checkpoints() {  # PREFIX VARIANT...: each run's last checkpoint, runs/PREFIX-VARIANT/checkpoint.msgpack, copied
  # to runs/last/PREFIX-VARIANT.msgpack (the suite labels a policy by its file's stem); the copies made, in `flyers`
  local prefix=$1 v; shift
  mkdir -p runs/last
  flyers=()
  for v in "$@"; do
    cp "runs/$prefix-$v/checkpoint.msgpack" "runs/last/$prefix-$v.msgpack" 2>/dev/null && flyers+=("runs/last/$prefix-$v.msgpack")
  done
}

flight_limit() {  # CALL_S FLY_S: seconds a flying process may take: FLY_LIMIT (default FLY_S), and no later than the
  # call's deadline, TOTAL (default CALL_S) seconds after the job started, less 25 s to bundle the results
  local left=$(( ${TOTAL:-$1} - SECONDS - 25 )) most=${FLY_LIMIT:-$2}
  echo $(( left < most ? left : most ))
}

robustness_eval() {  # DIR NAME SECONDS, then suite flags: one `swarm-sim eval --suite robustness` in the background,
  # its results folder DIR/NAME, its log DIR/NAME.log ending with its wall time
  local dir=$1 name=$2 limit=$3; shift 3
  /usr/bin/time -f "$name wall_s=%e" timeout "$limit" python3 -m swarm_sim.cli eval --suite robustness "$@" \
    --out "$dir/$name" --no-progress --compile-cache none > "$dir/$name.log" 2>&1 &
}

merge_suites() {  # DIR NAME LOG: each process's last lines in $OUT/LOG; every DIR/*/results.json merged by
  # tools/measure/validation_table.py into $OUT/NAME.json, its table in $OUT/NAME.md (and printed)
  tail -n 3 "$1"/*.log > "$OUT/$3"; cat "$OUT/$3"
  python3 tools/measure/validation_table.py "$1"/*/results.json --out "$OUT/$2.json" > "$OUT/$2.md"
  cat "$OUT/$2.md"
}

source "$here/jobs/$job.sh" "$@"
