"""The experiment matrix behind `swarm-sim eval` (being written)."""

from __future__ import annotations

import argparse

from swarm_sim.errors import UserError


def add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="a small version that runs in a few minutes on the CPU")
    parser.add_argument("--out", default="results", help="results folder (default results)")


def run_eval(args) -> int:
    raise UserError("swarm-sim eval is not built yet")
