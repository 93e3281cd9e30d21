# Any command after the device preamble (the wheels installed, PYTHONPATH set), e.g. a measurement of tools/measure:
#   bash tools/gpu/run.sh exec python3 tools/measure/density_flights.py --policies runs/a --out "$OUT/flights.jsonl"

[ $# -gt 0 ] || { echo "exec: name the command to run" >&2; exit 2; }
"$@"
