"""The results folder's text: report.md rendered from results.json's tables (one function per section), the
headline `swarm-sim eval` prints, and the seeds every number came from.

Nothing here computes a number: the tables come from tables.py, already in the results.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm_sim.experiments.matrix import Matrix, matrix_size_help, transfer_policy_seeds
from swarm_sim.experiments.provenance import training_machines


def format_cell(value, fmt: str) -> str:
    """One table cell as text; None (or a missing std) shows as '–'."""
    if value is None:
        return "–"
    if fmt == "text":
        return str(value)
    if fmt == "int":
        return str(int(value))
    if fmt.startswith("f"):
        return f"{value:.{int(fmt[1:])}f}"
    if fmt.startswith("pm"):
        mu, sd = value
        if mu is None:
            return "–"
        digits = int(fmt[2:])
        return f"{mu:.{digits}f}" if sd is None else f"{mu:.{digits}f} ± {sd:.{digits}f}"
    if fmt == "ratio":
        return f"{value[0]}/{value[1]}"
    raise ValueError(f"unknown cell format {fmt!r}")


def markdown_table(t: dict) -> str:
    names = [c["name"] for c in t["columns"]]
    lines = [f"### {t['title']}", "", "| " + " | ".join(names) + " |", "|" + "|".join("---" for _ in names) + "|"]
    for row in t["rows"]:
        lines.append("| " + " | ".join(format_cell(v, c["fmt"]) for v, c in zip(row, t["columns"], strict=True)) + " |")
    return "\n".join(lines)


def report_markdown(results: dict) -> str:
    tables = {t["id"]: t for t in results["tables"]}
    sections = (
        header_section(results),
        machine_section(results),
        matrix_section(results, tables),
        training_section(results, tables),
        transfer_section(tables),
        hops_section(results, tables),
        detail_section(results, tables),
    )
    return "\n".join(line for section in sections for line in section)


def header_section(results: dict) -> list[str]:
    m = results["matrix"]
    return [
        "# swarm-sim eval: GPG against baselines, transfer and hops",
        "",
        f"Mode **{m['mode']}**, written {results['finished']} in {results['timing_s']['total']:.0f} s wall.",
        "",
        "Reproduce every number with:",
        "",
        "```",
        results["command"],
        "```",
        "",
    ]


def machine_section(results: dict) -> list[str]:
    machine = results["machine"]
    return [
        "## Machine and code",
        "",
        f"- swarm-sim {results['code']['version']}, commit {results['code']['commit'] or 'unknown'}"
        + (" with local changes" if results["code"]["local_changes"] else ""),
        f"- platform: {machine['platform']} ({machine['processor']})",
        f"- CPUs: {machine['cpu_count']} ({machine['cpus_usable']} usable)",
        f"- jax {machine['jax']}, devices: {', '.join(machine['jax_devices'])}",
        f"- mujoco {machine['mujoco']}, python {machine['python']}",
        f"- compile cache: {results['compile_cache'] or 'off'} (compiled programs only; it changes wall times, never numbers)",
        f"- training runs trained on: {training_machines(results['runs'])}",
        "",
    ]


def matrix_section(results: dict, tables: dict) -> list[str]:
    m, seeds, size = results["matrix"], results["seeds"], results["size"]
    return [
        "## Matrix and seeds",
        "",
        f"- {size['training_runs']} training runs, {size['env_steps']:,} environment steps in all "
        f"({m['updates']} updates x {m['worlds']} worlds x {m['horizon']} steps each, the same for every algorithm); "
        f"{size['flights']} transfer flights, {size['skipped']} skipped."
        + (
            f" {size['training_runs_reused']} of the runs were trained earlier into this folder (`--shard` or an "
            "earlier `--resume`) with the same settings and reused; each run's own wall time is in results.json."
            if size.get("training_runs_reused")
            else ""
        ),
        f"- training seeds {', '.join(map(str, seeds['training']))}: parameters from PRNGKey(seed), the training key "
        f"PRNGKey(seed + 1); evaluations during training on scenarios from seed {seeds['eval']}, held-out tests on "
        f"{m['eval_episodes']} scenarios from seed {seeds['held_out']}.",
        f"- transfer: random start layouts seeded {', '.join(map(str, seeds['transfer_random_starts']))}; line, circle and swap "
        "layouts are deterministic. Every transfer controller is deterministic (GCN: mean action); the GCN policies of "
        f"training seeds {', '.join(map(str, seeds['transfer_policies']))} fly.",
        f"- this is the {m['mode']} matrix. {matrix_size_help()}",
        "",
        markdown_table(tables["timing"]),
        "",
    ]


def training_section(results: dict, tables: dict) -> list[str]:
    m = results["matrix"]
    return [
        "## Training curves (Fig. 3 of the paper)",
        "",
        "GPG: the GCN policy (K = 2 taps, graph rebuilt every step during training) trained by learn/trainer.py. "
        "VPG: GPG's estimator and hyperparameters with a per-robot MLP (64-64, ReLU; no graph, but the same "
        "observation, so it senses neighbours within 1.5 m through the neighbour-offset channel). "
        "PPO: one MLP on the concatenated observations of all "
        f"robots (64-64 tanh actor, separate critic), clipped surrogate (eps {m['ppo_clip']}), GAE (lambda 0.95), "
        f"{m['ppo_epochs']} epochs x {m['ppo_minibatches']} minibatches per batch, Adam lr {m['ppo_lr']}. "
        "Final training reward: the curve's y-axis (mean reward per step of the stochastic policy in the training env, "
        "where robots closer than delta + TrainConfig.collision_margin count as colliding) over the last tenth of the "
        "updates, mean ± std (population) over seeds. Held-out: the best checkpoint's mean action on fresh scenarios "
        "(trainer.HELD_OUT_SEED) with the true delta; success means every robot within epsilon of its goal at the end and no "
        "collision. goto and reactive fly the same held-out scenarios: their training reward is the training env's reward "
        "of those flights (the dashed lines on the curves), their held-out reward uses the true delta.",
        "",
        markdown_table(tables["training"]),
        "",
        "![training curves](training_curves.png)",
        "",
        markdown_table(tables["graph"]),
        "",
        "![static against dynamic graph](graph_static_dynamic.png)",
        "",
    ]


def transfer_section(tables: dict) -> list[str]:
    return [
        "## Transfer (Fig. 5 of the paper)",
        "",
        "Policies trained on few robots fly larger swarms with the graph rebuilt every step. Controllers: goto "
        "(control/goto.py: straight at the goal, no communication), reactive (control/reactive.py: goto plus "
        "repulsion from neighbours within 1.2 m with a sideways component), gpg-<n>r-k<K> (a GCN with K taps trained on n "
        "robots; the best checkpoint of each listed training seed flies every cell). Each flight lasts what `swarm-sim fly` "
        "gives it: 1.5 x the longest straight path / v_max + 15 s. Columns: share of robots within epsilon of their goals at "
        "the end (mean over flights); full success (flights with every robot at its goal and no collision); colliding pairs "
        "per flight (pairs ever closer than delta); the smallest separation over the flights; time until every robot was at "
        "its goal (mean over flights that got there, even if some left it again).",
        "",
        "How they fly (same numbers, fewer compilations): goto flies as the reactive controller with its avoidance gain at "
        "0, which adds exactly 0 to goto_policy_fn's action; GCNs with fewer taps fly as the widest GCN with the extra taps' "
        "weights zero, the same function; flights of one size share one program in which each stops at its own "
        "length. tests/integration/test_eval.py checks all three, and one flight against `swarm-sim fly`.",
        "",
        markdown_table(tables["transfer"]),
        "",
        "![transfer](transfer.png)",
        "",
    ]


def hops_section(results: dict, tables: dict) -> list[str]:
    m = results["matrix"]
    return [
        "## Hops",
        "",
        "K is the number of taps of every graph filter (S^0 .. S^(K-1)), PolicyConfig.hops: K = 1 uses no graph at all (a "
        "per-robot MLP with the GCN's widths; robots still sense neighbours through the observation's proximity channel), "
        "K = 2 reaches one-hop neighbours, K = 3 two hops. The figure-of-eight policy (the paper's '3-hop', 5 robots) is "
        f"gpg-{m['fig8_robots']}r-k{m['fig8_hops']} here; --fig8-hops 4 gives it three-hop reach.",
        "",
        markdown_table(tables["hops"]),
        "",
        "![hops](hops.png)",
        "",
    ]


def detail_section(results: dict, tables: dict) -> list[str]:
    lines = ["## Transfer by formation and start", ""]
    for n in results["matrix"]["transfer_robots"]:
        lines += [markdown_table(tables[f"transfer-{n}"]), ""]
    if "skipped" in tables:
        lines += [markdown_table(tables["skipped"]), ""]
    return lines


def headline(results: dict, out: Path) -> str:
    """What `swarm-sim eval` prints at the end: where the results are, and the training table in one line per row."""
    total = results["timing_s"]["total"]
    lines = [f"wrote {out / 'report.md'}, {out / 'results.json'} and {len(results['plots'])} plots in {total:.0f} s"]
    t = next(t for t in results["tables"] if t["id"] == "training")
    for row in t["rows"]:
        reward, held_out, success = format_cell(row[3], "pm3"), format_cell(row[4], "pm3"), format_cell(row[5], "pm2")
        lines.append(f"  {row[0]:>8} {row[1]:>3} robots: training reward {reward}, held-out reward {held_out}, success {success}")
    return "\n".join(lines)


def write_results(out: Path, results: dict) -> None:
    from swarm_sim.core.io_utils import atomic_write_text

    atomic_write_text(out / "results.json", json.dumps(results, indent=1))
    atomic_write_text(out / "report.md", report_markdown(results))


def seeds_of(m: Matrix) -> dict[str, Any]:
    """Every seed behind the numbers: training, evaluation during training, held-out tests, transfer."""
    from swarm_sim.learn.trainer import EVAL_SEED, HELD_OUT_SEED

    return {
        "training": list(m.seeds),
        "eval": EVAL_SEED,
        "held_out": HELD_OUT_SEED,
        "transfer_random_starts": list(range(m.transfer_seeds)),
        "transfer_policies": list(transfer_policy_seeds(m)),
    }
