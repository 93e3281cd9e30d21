"""`swarm-sim train` around the one trainer: the run's recordings (the Agent comes from learn/agents/common.py
build_agent).

The trainer (learn/trainer.py) imports no app; recordings come in through its Hooks: one evaluation flight per
evaluation (recordings/eval-update<N>.rrd, flown by the same flight program as `fly`) and the training scalars
(training.rrd, named by run, with notes that list those flights and say what the evaluation numbers count), after the
caller's own hooks (curve.png: experiments/plots.py curve_hooks, which cli/train.py passes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import numpy as np

from swarm_sim.learn import distributed, flights, trainer
from swarm_sim.learn.agents.common import EVAL_SEED, Agent


def train_run(
    run: str | Path,
    agent: Agent,
    resume: bool = False,
    progress: bool = True,
    record: bool = True,
    writer: bool = True,
    hooks: trainer.Hooks = trainer.Hooks(),
    stop_after: int | None = None,
) -> dict[str, Any] | None:
    """Train `agent` into `run` with the trainer and `hooks`; with `record`, then Rerun recordings of its evaluations
    and scalars. `stop_after`: the trainer's (None back when it stopped there).

    `writer` False (a process other than 0 of several): the same training, no files and no recordings.
    """
    if record:
        hooks = trainer.combine(hooks, recording_hooks(Path(run), agent))
    return trainer.train(run, agent, resume=resume, progress=progress, hooks=hooks, writer=writer, stop_after=stop_after)


def run_settings(agent: Agent, run: Path, resume: bool) -> dict[str, Any]:
    """What every process of one run must agree on: the configs, and when resuming the files it starts from."""
    settings = trainer.run_config(agent)
    if resume:
        settings["resume"] = {name: distributed.file_digest(run / name) for name in (trainer.CHECKPOINT, trainer.BEST)}
    return settings


def recording_hooks(run: Path, agent: Agent) -> trainer.Hooks:
    """Hooks that record one evaluation flight (the first evaluation scenario) per evaluation, and the scalars."""
    from swarm_sim.apps import record

    swarm = agent.swarm.at_test_time()
    starts, goals = agent.env.scenario_fn(jax.random.PRNGKey(EVAL_SEED))
    starts, goals = np.asarray(starts)[:, :2], np.asarray(goals)[:, :2]
    program = flights.flights_fn(agent.eval_env, agent.policy_of, keep_trajectory=True)  # compiled once per run
    swap = float(np.max(np.abs(goals + starts))) <= 0.26  # swap goals are antipodal points, jittered by 0.25 m at most
    scenario = f"{'swap' if swap else 'line of goals'}, first evaluation scenario (seed {EVAL_SEED})"

    def on_evaluation(update: int, params) -> None:
        numbers, traj = flights.fly_batch(
            program, params, [starts], [goals], [agent.train_cfg.horizon], [EVAL_SEED], swarm, cap=1, step_bucket=1
        )
        folder = run / "recordings"
        folder.mkdir(exist_ok=True)
        info = {"policy": f"{agent.algorithm} policy at update {update}", "scenario": scenario, "update": update}
        info.update(success=numbers[0]["success"], collisions=numbers[0]["collisions"])
        episodes = agent.train_cfg.eval_episodes
        info["of the evaluation"] = f"episode 1 of {episodes}: eval_collisions in training.rrd counts all {episodes}"
        record.write_flight(folder / f"eval-update{update:05d}.rrd", traj, info, swarm.task)

    def on_finish(run_dir: Path) -> None:
        rows = trainer.read_metrics(run_dir)
        name = f"training {run_dir.name}: {agent.algorithm}, {agent.train_cfg.robots} robots"
        record.write_training(run_dir / "training.rrd", rows, name, training_notes(run_dir, agent, rows))

    return trainer.Hooks(on_evaluation=on_evaluation, on_finish=on_finish)


def training_notes(run: Path, agent: Agent, rows: list[dict[str, Any]]) -> str:
    """The training recording's document: the run, what its evaluation numbers count, its evaluation flights."""
    tc = agent.train_cfg
    flights = sorted(p.name for p in (run / "recordings").glob("eval-update*.rrd"))
    wall = f"; {rows[-1]['time_s']:.0f} s of wall time" if rows and "time_s" in rows[-1] else ""
    lines = [
        f"# {run.name}",
        "",
        f"{agent.algorithm}, {tc.robots} robots, {len(rows)} updates of {tc.worlds} worlds x {tc.horizon} steps, "
        f"seed {tc.seed}{wall}.",
        "",
        f"**eval_*** numbers are over all {tc.eval_episodes} episodes of each evaluation (seed {EVAL_SEED}): "
        "eval_collisions counts the collision pairs of all of them. The flight recorded at each evaluation is its "
        "first episode only, so its own collisions can be fewer.",
    ]
    if flights:
        lines += ["", f"Evaluation flights in recordings/: {', '.join(flights)}. Open them beside this recording:", ""]
        lines.append(f"    swarm-sim view {run}/training.rrd {run}/recordings/eval-update*.rrd")
    return "\n".join(lines) + "\n"
