# Training runs side by side on one GPU: one argument per run, its name and then its `swarm-sim train` flags, e.g.
#   bash tools/gpu/run.sh train "base --algo gppo --robots 16" "cv --algo gppo --robots 16 --closing-velocity"
# Each trains runs/NAME within LIMIT s (default 330; the trainer saves its checkpoint on SIGTERM); MEM_FRACTION
# (default: 0.8 shared by the runs) is each process's share of the card. A carried runs.tgz is unpacked first.
# Results: $OUT/train.log (every run's flags, log tail, summary and last metrics row), runs.tgz, versions.txt.

[ $# -gt 0 ] || { echo "train: name at least one run: \"NAME FLAGS...\" per argument" >&2; exit 2; }
export XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-$(python3 -c "print(round(0.8 / $#, 3))")}
train_runs "$@"
