"""The experiment matrix as data (no JAX): presets and flags, training runs counted by hand (shared runs once),
transfer cells, and the command that reproduces a matrix."""

from __future__ import annotations

import pytest

from swarm_sim.cli import build_parser
from swarm_sim.cli.eval_flags import eval_request
from swarm_sim.core.errors import UserError
from swarm_sim.experiments import matrix
from swarm_sim.experiments.matrix import RunSpec


def request(*argv: str):
    return eval_request(build_parser().parse_args(["eval", *argv]))


def parse(*argv: str) -> matrix.Matrix:
    return request(*argv).matrix()


def test_quick_matrix_runs_by_hand():
    m = parse("--quick", "--algorithms", "gpg,vpg,ppo")
    assert (m.seeds, m.algorithms, m.robots_train, m.hops, m.hops_robots) == (
        (0, 1),
        ("gpg", "vpg", "ppo"),
        (3, 10),
        (1, 2, 3),
        3,
    )
    assert (m.graph_robots, m.fig8_robots, m.fig8_hops) == (10, 5, 3)
    specs = matrix.training_runs(m)
    # Asked for per seed: 6 curve runs (3 algorithms x {3, 10} robots), the graph study's static and dynamic runs at
    # 10 robots, the hops study's K = 1, 2, 3 at 3 robots and the figure-of-eight run: 12. Two of them are curve runs
    # already (the dynamic 10-robot graph run and the K=2 3-robot hops run), so 10 distinct runs per seed.
    families = [
        "gpg-3robots-k2-dynamic",  # curve run = the hops study's K=2 run
        "gpg-10robots-k2-dynamic",  # curve run = the graph study's dynamic run
        "vpg-3robots",
        "vpg-10robots",
        "ppo-3robots",
        "ppo-10robots",
        "gpg-10robots-k2-static",
        "gpg-3robots-k1-dynamic",
        "gpg-3robots-k3-dynamic",
        "gpg-5robots-k3-dynamic",
    ]
    assert [s.id for s in specs] == [f"{f}-seed{s}" for f in families for s in (0, 1)]  # first appearance kept, in order
    assert len(specs) == 20
    for s in (0, 1):
        curve = RunSpec("gpg", 3, matrix.MAIN_HOPS, matrix.MAIN_DYNAMIC, s)
        hops_k2 = RunSpec("gpg", m.hops_robots, 2, matrix.MAIN_DYNAMIC, s)
        assert curve == hops_k2 and specs.count(curve) == 1
        graph_dynamic = RunSpec("gpg", m.graph_robots, matrix.MAIN_HOPS, True, s)
        assert graph_dynamic == RunSpec("gpg", 10, matrix.MAIN_HOPS, matrix.MAIN_DYNAMIC, s) and specs.count(graph_dynamic) == 1


def full_size_by_hand(algorithms: int = 3) -> int:
    """3 seeds x (each of the algorithms at 3, 5 and 10 robots + static at 10 (dynamic at 10 is a curve run) + K=1, K=3
    at 3 robots (K=2 is a curve run) + the figure-of-eight run)."""
    return 3 * (3 * algorithms + 1 + 2 + 1)


def test_full_matrix_size():
    m = parse()
    assert m.algorithms == matrix.PAPER_ALGORITHMS == ("gpg", "vpg", "ppo") and len(m.seeds) == 3 and m.robots_train == (3, 5, 10)
    assert len(matrix.training_runs(m)) == full_size_by_hand()
    assert f"{full_size_by_hand()} training runs" in matrix.size_summary(matrix.FULL)
    assert full_size_by_hand() == 39
    m = parse("--algorithms", ",".join(matrix.ALGORITHMS))  # gppo too, when asked for
    assert len(matrix.training_runs(m)) == full_size_by_hand(len(matrix.ALGORITHMS)) == 48


def test_transfer_cells():
    m = parse("--quick", "--formations", "arrowhead,circle,figure8,grid,swap")
    cells = matrix.transfer_cells(m)
    assert all(c.start == "circle" for c in cells if c.formation == "swap")
    # per swarm size: 4 formations x 2 starts x 1 seed, plus swap once
    assert len(cells) == len(m.transfer_robots) * (4 * len(m.starts) + 1) == 4 * 9
    assert len(set(cells)) == len(cells)
    m = parse("--quick", "--formations", "arrowhead,circle,figure8,grid,swap", "--transfer-seeds", "3", "--transfer-robots", "11")
    cells = matrix.transfer_cells(m)
    # random starts fly 3 seeds, circle starts one: 4 formations x (3 + 1) + swap
    assert len(cells) == 4 * 4 + 1
    assert {c.seed for c in cells if c.start == "random"} == {0, 1, 2} and {c.seed for c in cells if c.start == "circle"} == {0}


def test_flags_override_the_preset_and_the_command_reproduces_it():
    r = request("--quick", "--seeds", "4,5,4", "--updates", "7", "--formations", "swap,grid")
    m = r.matrix()
    assert m.seeds == (4, 5) and m.updates == 7 and m.formations == ("swap", "grid") and m.worlds == matrix.QUICK["worlds"]
    command = matrix.command_of(m, "out", r.flags)
    assert command.startswith("swarm-sim eval --quick --out out --seeds 4,5 ")
    assert parse(*command.split()[2:]) == m  # every setting explicit: the same matrix back


def test_ppo_minibatches_beyond_the_batch_is_a_user_error():
    with pytest.raises(UserError, match="--ppo-minibatches 4 exceeds the 2 samples per batch"):
        parse("--quick", "--worlds", "1", "--horizon", "2", "--ppo-minibatches", "4")
    assert parse("--quick", "--worlds", "1", "--horizon", "2", "--ppo-minibatches", "4", "--algorithms", "gpg,vpg").worlds == 1
