"""The report's figures, one function each: training curves, static against dynamic graph, hops, transfer; and one
run folder's curve.png, drawn by a trainer hook (`curve_hooks`) for `swarm-sim train` and the matrix's runs alike.

matplotlib (Agg) and NumPy are imported inside the functions; every PNG is written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

from swarm_sim.experiments.matrix import MAIN_DYNAMIC, MAIN_HOPS, Matrix, RunSpec, gcn_label
from swarm_sim.experiments.tables import controller_order, curves_of, summarise_flights


def write_plots(m: Matrix, out: Path, runs: list[dict], refs: list[dict], flights: list[dict]) -> list[str]:
    """Write the four figures into `out`; returns their file names."""
    import matplotlib

    matplotlib.use("Agg")

    curves = curves_of(m, runs)
    figures = {
        "training_curves.png": lambda: training_curves_figure(m, curves, refs),
        "graph_static_dynamic.png": lambda: graph_figure(m, curves, refs),
        "hops.png": lambda: hops_figure(m, curves, refs, flights),
        "transfer.png": lambda: transfer_figure(m, flights),
    }
    for name, figure in figures.items():
        savefig(figure(), out / name)
    return list(figures)


def training_curves_figure(m: Matrix, curves: dict, refs: list[dict]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(m.robots_train), figsize=(4.2 * len(m.robots_train), 3.6), squeeze=False)
    for ax, n in zip(axes[0], m.robots_train, strict=True):
        for algo in m.algorithms:
            _plot_curve(ax, curves.get(RunSpec(algo, n, MAIN_HOPS if algo == "gpg" else 0, MAIN_DYNAMIC, 0).family), algo.upper())
        _reference_lines(ax, refs, n)
        ax.set(title=f"{n} robots", xlabel="update", ylabel="mean reward per step")
        ax.legend(fontsize=7)
    return fig


def graph_figure(m: Matrix, curves: dict, refs: list[dict]):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for dynamic in (False, True):
        fam = RunSpec("gpg", m.graph_robots, MAIN_HOPS, dynamic, 0).family
        _plot_curve(ax, curves.get(fam), "dynamic graph" if dynamic else "static graph")
    _reference_lines(ax, refs, m.graph_robots)
    ax.set(title=f"GPG, {m.graph_robots} robots", xlabel="update", ylabel="mean reward per step")
    ax.legend(fontsize=7)
    return fig


def hops_figure(m: Matrix, curves: dict, refs: list[dict], flights: list[dict]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for k in m.hops:
        _plot_curve(axes[0], curves.get(RunSpec("gpg", m.hops_robots, k, MAIN_DYNAMIC, 0).family), f"K = {k}")
    _reference_lines(axes[0], refs, m.hops_robots)
    axes[0].set(title=f"GPG training, {m.hops_robots} robots", xlabel="update", ylabel="mean reward per step")
    axes[0].legend(fontsize=7)
    _transfer_lines(axes[1], m, flights, ["goto", "reactive"] + [gcn_label(m.hops_robots, k) for k in m.hops], "share_at_goal")
    axes[1].set(title="transfer", xlabel="robots", ylabel="share of robots at goal", ylim=(-0.02, 1.02))
    return fig


def transfer_figure(m: Matrix, flights: list[dict]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    _transfer_lines(axes[0], m, flights, controller_order(m), "share_at_goal")
    axes[0].set(xlabel="robots", ylabel="share of robots at goal", ylim=(-0.02, 1.02), title="transfer: at goal")
    _transfer_lines(axes[1], m, flights, controller_order(m), "collisions_per_robot")
    axes[1].set(xlabel="robots", ylabel="colliding pairs per robot", title="transfer: collisions")
    return fig


def curve_hooks(algorithm: str):
    """trainer.Hooks that draw the run folder's curve.png once the run is finished (a resumed one too)."""
    from swarm_sim.learn import trainer

    return trainer.Hooks(on_finish=lambda run: write_curve(run, algorithm))


def write_curve(run: Path, algorithm: str) -> Path:
    """A run folder's curve.png from its metrics.jsonl: mean reward per update and evaluation success."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarm_sim.learn.trainer import read_metrics

    rows = read_metrics(run)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot([r["update"] for r in rows], [r["reward"] for r in rows], lw=0.8)
    ax[0].set(xlabel="update", ylabel="mean reward per step", title=f"{algorithm.upper()} training reward")
    ev_rows = [r for r in rows if "eval_success" in r]
    ax[1].plot([r["update"] for r in ev_rows], [r["eval_success"] for r in ev_rows], marker="o")
    ax[1].set(xlabel="update", ylabel="success rate", ylim=(-0.02, 1.02), title="evaluation (mean action)")
    savefig(fig, out := run / "curve.png")
    return out


def savefig(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from swarm_sim.core.io_utils import atomic_write_bytes

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _plot_curve(ax, stats: dict | None, label: str, **style) -> None:
    import numpy as np

    if stats is None:
        return
    x = np.arange(1, len(stats["mean"]) + 1)
    mu, sd = np.asarray(stats["mean"]), np.asarray(stats["std"])
    (line,) = ax.plot(x, mu, lw=1.2, label=label, **style)
    ax.fill_between(x, mu - sd, mu + sd, color=line.get_color(), alpha=0.2, lw=0)


def _reference_lines(ax, refs: list[dict], robots: int) -> None:
    for r in refs:
        if r["robots"] == robots:
            style = {"goto": ("k", "--"), "reactive": ("tab:gray", ":")}[r["controller"]]
            ax.axhline(r["mean_training_reward"], color=style[0], ls=style[1], lw=1, label=r["controller"])


def _transfer_lines(ax, m: Matrix, flights: list[dict], controllers: list[str], what: str) -> None:
    for c in controllers:
        xs, ys = [], []
        for n in m.transfer_robots:
            group = [f for f in flights if f["robots"] == n and f["controller"] == c]
            if group:
                s = summarise_flights(group)
                xs.append(n)
                ys.append(s["share_at_goal"] if what == "share_at_goal" else s["collisions"] / n)
        if xs:
            ax.plot(xs, ys, marker="o", lw=1.2, label=c)
    ax.set_xscale("log")
    ax.legend(fontsize=7)
