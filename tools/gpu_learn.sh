#!/usr/bin/env bash
# Learning runs on one GPU in one device call (device tool): graph PPO against GPG at the same environment-step
# budget, team against per-robot reward, with and without the size curriculum, all trained on <= 16 robots; then
# every policy flies the density benchmark's scenarios zero-shot. Installs the carried wheels (.whl: mujoco,
# mujoco-core, mujoco-mjx, trimesh, glfw, pyopengl, pyrvo for Python 3.12). Results land in $OUT:
# runs.tgz (every run folder), train.log, flights.jsonl, versions.txt. TRAIN=0 FLY=1 with runs.tgz carried flies only.
source "$(dirname "$0")/gpu_env.sh"  # OUT, the wheels, PYTHONPATH, versions.txt, gpu_train
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.15
LIMIT=${LIMIT:-330}  # seconds per training process; all run at once, sharing the GPU
UPDATES=${UPDATES:-400}
WORLDS=${WORLDS:-512}
mkdir -p runs
[ -f runs.tgz ] && tar xzf runs.tgz  # carried from an earlier call: fly without training again
train() { gpu_train "$1" --worlds "$WORLDS" --updates "$UPDATES" "${@:2}"; }  # name, then swarm-sim train flags
if [ "${TRAIN:-1}" = 1 ]; then
common=(--scenario density --robots 10)
train gppo-robot-10 --algo gppo --reward per_robot "${common[@]}" &
train gppo-team-10 --algo gppo --reward team "${common[@]}" &
train gpg-team-10 --algo gpg --reward team "${common[@]}" &
train gppo-robot-curr --algo gppo --reward per_robot --scenario density --robots 16 --curriculum 4,8,16 &
train gppo-robot-16 --algo gppo --reward per_robot --scenario density --robots 16 &
wait
tar czf "$OUT/runs.tgz" runs
fi
if [ "${FLY:-0}" = 1 ]; then
  runs=$(ls -d runs/*/ 2>/dev/null | tr '\n' ',')
  timeout "${FLY_LIMIT:-500}" python3 tools/density_flights.py --policies "$runs" --robots 16,64,256 --seeds 2 \
    --out "$OUT/flights.jsonl" > /tmp/flights.log 2>&1; echo "flights exit $?"; tail -n 3 /tmp/flights.log
fi
cat /tmp/*.log > "$OUT/train.log" 2>/dev/null
