"""`swarm-sim eval` end to end: a tiny matrix trained as a split run would (--shard, then --resume), its Markdown tables
parsed and checked against results.json and the raw numbers behind them, and a transfer flight against `fly`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from swarm_sim.apps import fly
from swarm_sim.cli import build_parser
from swarm_sim.cli.eval_flags import eval_request
from swarm_sim.experiments.matrix import training_runs
from swarm_sim.learn.agents.common import HELD_OUT_SEED
from tests.conftest import assert_user_error, run_cli

pytestmark = pytest.mark.slow  # every test here uses the trained tiny matrix


TINY = [
    "--quick",
    "--algorithms", "gpg,ppo",  # vpg trains, resumes and flies in tests/cli/test_train.py
    "--seeds", "0,1",
    "--robots-train", "3",
    "--updates", "2",
    "--worlds", "4",
    "--horizon", "20",
    "--eval-every", "1",
    "--eval-episodes", "4",
    "--hops", "2",
    "--graph-robots", "3",
    "--fig8-robots", "3",
    "--fig8-hops", "2",
    "--transfer-robots", "11",
    "--formations", "arrowhead,swap",
    "--starts", "random,circle",
    "--transfer-policy-seeds", "2",
    "--no-progress",
]  # fmt: skip


def parse_markdown_tables(text: str) -> dict[str, list[list[str]]]:
    """{title: [header, row, ...]} for every '### title' followed by a pipe table."""
    tables, lines = {}, text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("### "):
            body = []
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    if body:
                        break
                    continue
                body.append([c.strip() for c in row.strip().strip("|").split("|")])
            tables[line[4:]] = [body[0]] + body[2:]  # drop the |---| line
    return tables


def cell_matches(text: str, value, fmt: str) -> bool:
    """Does a rendered cell show `value`, to the precision it is printed with?"""

    def close(t: str, v) -> bool:
        if v is None:
            return t == "–"
        decimals = len(t.split(".")[1]) if "." in t else 0
        return abs(float(t) - float(v)) <= 0.5 * 10**-decimals + 1e-9

    if value is None or (fmt.startswith("pm") and value[0] is None):
        return text == "–"
    if fmt == "text":
        return text == str(value)
    if fmt == "ratio":
        return text == f"{value[0]}/{value[1]}"
    if fmt.startswith("pm"):
        parts = text.split(" ± ")
        return close(parts[0], value[0]) and (value[1] is None if len(parts) == 1 else close(parts[1], value[1]))
    return close(text, value)


@pytest.fixture(scope="module")
def tiny_results(tmp_path_factory):
    """The tiny matrix as a split run would make it: `--shard 0/2` trains half the runs, `--resume` the rest."""
    out = tmp_path_factory.mktemp("eval") / "results"
    cache = tmp_path_factory.mktemp("jax-cache")
    proc = run_cli("eval", *TINY, "--out", str(out), "--compile-cache", str(cache), "--shard", "0/2", timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ids = [spec.id for spec in training_runs(eval_request(build_parser().parse_args(["eval", *TINY])).matrix())]
    assert sorted(p.parent.name for p in (out / "runs").glob("*/record.json")) == sorted(ids[0::2])
    assert not (out / "report.md").exists() and "then the same command without --shard" in proc.stdout
    first = {i: (out / "runs" / i / "metrics.jsonl").stat().st_mtime_ns for i in ids[0::2]}
    (out / "runs" / ids[1]).mkdir()  # what a killed run leaves: a folder with no record.json, trained again
    proc = run_cli("eval", *TINY, "--out", str(out), "--compile-cache", str(cache), "--resume", timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert first == {i: (out / "runs" / i / "metrics.jsonl").stat().st_mtime_ns for i in ids[0::2]}, "a reused run was retrained"
    return out, json.loads((out / "results.json").read_text()), (out / "report.md").read_text(), proc


def test_resume_refuses_runs_trained_with_other_settings(tiny_results):
    out = tiny_results[0]
    args = list(TINY)
    args[args.index("--updates") + 1] = "3"
    assert_user_error(run_cli("eval", *args, "--out", str(out), "--resume"), "trained with other settings")


def test_eval_writes_report_json_and_plots(tiny_results):
    out, res, report, proc = tiny_results
    for name in ("training_curves.png", "graph_static_dynamic.png", "hops.png", "transfer.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in report
    assert sorted(res["plots"]) == sorted(p.name for p in out.glob("*.png"))
    for run in res["runs"]:  # every run folder has its own curve (the trainer's hook, as for `swarm-sim train`)
        assert (out / run["dir"] / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", run["id"]
    assert not list(out.glob(".*.tmp")), "a temporary file was left behind"
    # machine, seeds, timing and the reproducing command are recorded
    assert res["machine"]["cpu_count"] >= 1 and res["machine"]["jax_devices"]
    assert f"CPUs: {res['machine']['cpu_count']}" in report and res["machine"]["jax"] in report
    assert res["code"]["version"] and f"swarm-sim {res['code']['version']}, commit" in report
    assert res["seeds"]["training"] == [0, 1] and res["seeds"]["held_out"] == HELD_OUT_SEED
    assert {"training", "reference controllers", "transfer", "total"} <= set(res["timing_s"])
    assert res["command"].startswith("swarm-sim eval --quick") and res["command"] in report
    assert res["size"]["training_runs_reused"] == (len(res["runs"]) + 1) // 2  # the shard's runs
    assert "training, sum of each run's own wall time" in res["timing_s"]
    machine = f"{res['machine']['cpu_count']} CPUs, 1 x cpu:"
    assert all(r["machine"].startswith(machine) for r in res["runs"])
    assert f"- training runs trained on: {res['runs'][0]['machine']} ({len(res['runs'])} runs)" in report
    assert "training reward" in proc.stdout and "held-out reward" in proc.stdout


def test_every_markdown_table_matches_the_json(tiny_results):
    _, res, report, _ = tiny_results
    md = parse_markdown_tables(report)
    assert {t["id"] for t in res["tables"]} >= {"training", "graph", "hops", "transfer", "transfer-11", "timing"}
    for t in res["tables"]:
        assert t["title"] in md, t["title"]
        header, *rows = md[t["title"]]
        assert header == [c["name"] for c in t["columns"]]
        assert len(rows) == len(t["rows"]) > 0, t["id"]
        for row_text, row in zip(rows, t["rows"], strict=True):
            for text, value, col in zip(row_text, row, t["columns"], strict=True):
                assert cell_matches(text, value, col["fmt"]), (t["id"], col["name"], text, value)


def test_json_tables_follow_from_the_raw_numbers(tiny_results):
    out, res, _, _ = tiny_results
    # training table: final reward from each run's metrics.jsonl, equal env-step budgets across algorithms
    training = {(r[0], r[1]): r for r in next(t for t in res["tables"] if t["id"] == "training")["rows"]}
    for algo in ("gpg", "ppo"):
        runs = [r for r in res["runs"] if r["algo"] == algo and r["robots"] == 3 and r["dynamic"] and r["hops"] in (0, 2)]
        assert sorted(r["seed"] for r in runs) == [0, 1]
        finals, held_out = [], []
        for r in runs:
            rows = [json.loads(line) for line in (out / r["dir"] / "metrics.jsonl").read_text().splitlines()]
            assert [row["update"] for row in rows] == [1, 2] and "eval_success" in rows[-1]
            finals.append(rows[-1]["reward"])  # 2 updates: the last tenth is the last update
            summary = json.loads((out / r["dir"] / "summary.json").read_text())
            assert summary["held_out_success"] == r["held_out_success"]
            held_out.append(summary["held_out_reward"])
        row = training[(algo, 3)]
        assert row[3][0] == pytest.approx(sum(finals) / 2, rel=1e-6)
        assert row[3][1] == pytest.approx(abs(finals[0] - finals[1]) / 2, rel=1e-5, abs=1e-7)
        assert row[4][0] == pytest.approx(sum(held_out) / 2, rel=1e-6)
        assert row[7] == 4 * 20 * 2  # worlds x horizon x updates: the same budget for every algorithm
    # transfer summary: recomputed from the per-flight records
    summary = next(t for t in res["tables"] if t["id"] == "transfer")
    assert {r[1] for r in summary["rows"]} == {"goto", "reactive", "gpg-3r-k2"}
    for robots, controller, flights, share, success, collisions, min_sep, ttf in summary["rows"]:
        group = [f for f in res["flights"] if f["robots"] == robots and f["controller"] == controller]
        assert flights == len(group) > 0
        assert share == pytest.approx(np.mean([f["robots_at_goal"] / robots for f in group]))
        assert success == [sum(f["success"] for f in group), len(group)]
        assert collisions == pytest.approx(np.mean([f["collisions"] for f in group]))
        assert min_sep == pytest.approx(min(f["min_separation_m"] for f in group))
        formed = [f["time_to_formation_s"] for f in group if f["time_to_formation_s"] is not None]
        assert (ttf is None and not formed) or ttf == pytest.approx(np.mean(formed))
    # the GCN policy flew once per training seed on every cell; swap fixes its own start
    gcn = [f for f in res["flights"] if f["controller"] == "gpg-3r-k2"]
    assert sorted({f["policy_seed"] for f in gcn}) == [0, 1]
    assert {(f["formation"], f["start"]) for f in gcn} == {("arrowhead", "random"), ("arrowhead", "circle"), ("swap", "circle")}
    assert all(math.isfinite(f["mean_reward"]) for f in res["flights"])


def test_eval_flight_matches_swarm_sim_fly(tiny_results):
    """A transfer row is what `swarm-sim fly` reports for the same scenario and policy."""
    out, res, _, _ = tiny_results
    flight = next(f for f in res["flights"] if f["controller"] == "gpg-3r-k2" and f["formation"] == "arrowhead")
    run = next(r for r in res["runs"] if r["id"] == f"gpg-3robots-k2-dynamic-seed{flight['policy_seed']}")
    scn = fly.build_scenario(11, flight["formation"], flight["start"], flight["seed"])
    summary, _ = fly.fly(scn, fly.FlightRequest(policy=out / run["dir"]))
    for key in ("robots_at_goal", "success", "collisions"):
        assert summary[key] == flight[key], key
    assert summary["min_separation_m"] == pytest.approx(flight["min_separation_m"], abs=1e-3)
