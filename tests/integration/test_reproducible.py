"""Pinned behaviour: a tiny training run and its flight through the CLI give the numbers recorded in
docs/data/golden.json before the package was reorganised: counts exactly, floats to float32 rounding, which differs in
the last bits between CPU models (tools/dev/golden.py; its `check` also covers the shipped flights and a tiny eval)."""

from __future__ import annotations

import importlib.util
import json

import pytest

from tests.conftest import ROOT, in_process


def golden_tool():
    spec = importlib.util.spec_from_file_location("golden", ROOT / "tools" / "dev" / "golden.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_training_and_its_flight_are_as_recorded(tmp_path, monkeypatch):
    """The golden tool's tiny training run (every metrics row and the held-out summary) and its flight through
    main(argv) in this process (the same code as its subprocesses, with the programs earlier tests compiled). The
    record's other flights (the shipped policy and go-to-goal, about half of this test's time) and its tiny eval are
    checked by `python tools/dev/golden.py check docs/data/golden.json`, which runs them all as processes."""
    golden = golden_tool()

    def cli(*args: str) -> str:
        proc = in_process(*args)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return proc.stdout

    monkeypatch.setattr(golden, "cli", cli)
    shipped = len(golden.FLIGHTS)  # the flights before the run's own, last in the record
    monkeypatch.setattr(golden, "FLIGHTS", [])
    recorded = json.loads((ROOT / "docs" / "data" / "golden.json").read_text())
    got = golden.training_and_flights(tmp_path)
    assert got["train_rows"] and len(got["flights"]) == 1
    want = {"train_rows": recorded["train_rows"], "train_summary": recorded["train_summary"]}
    assert golden.diff({**want, "flights": recorded["flights"][shipped:]}, got) == []


def test_the_check_tolerates_last_bits_and_nothing_more():
    golden = golden_tool()
    want = {"train_rows": [{"loss": 0.03951885923743248, "update": 1}], "flights": [{"min_separation_m": 1.1673}]}
    last_bits = {"train_rows": [{"loss": 0.03951886668801308, "update": 1}], "flights": [{"min_separation_m": 1.1674}]}
    assert golden.diff(want, last_bits) == []  # what another CPU model gave (2026-12-18)
    assert golden.diff({"eval_flights": [0.006218606140464544]}, {"eval_flights": [0.006214674562215805]}) == []
    renamed = {"flights": [{"controller": "gcn"}]}  # the learned controller's name when the record was made
    assert golden.diff(renamed, {"flights": [{"controller": "learned"}]}) == []
    assert golden.diff(renamed, {"flights": [{"controller": "goto"}]}) and golden.diff(renamed, renamed)
    moved = {"train_rows": [{"loss": 0.0394, "update": 1}], "flights": [{"min_separation_m": 1.1676}]}
    assert len(golden.diff(want, moved)) == 2
    assert golden.diff(want, {"train_rows": [{"loss": 0.03951885923743248, "update": 2}], "flights": want["flights"]})
