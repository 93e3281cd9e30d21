"""The trainer's loop state and hooks, without training: which evaluation is kept as the best, what the checkpoints'
meta holds, and hooks combined in order (how `swarm-sim train` adds curve.png before its recordings)."""

from __future__ import annotations

from swarm_sim.learn.agents.common import TrainState
from swarm_sim.learn.trainer import Hooks, LoopState, combine


def evaluation(update: int, success: float, collisions: int) -> dict:
    return {"update": update, "eval_success": success, "eval_collisions": collisions}


def state_after(last_eval: dict, best: dict | None, params: str) -> LoopState:
    ts = TrainState(params=params, opt_state=None, key=None, update=last_eval["update"])
    return LoopState(ts, best=best, best_params="earlier params" if best else None, last_eval=last_eval)


def test_keep_best_takes_better_or_equal_evaluations_with_their_parameters():
    first = evaluation(1, 0.5, 2)
    kept, improved = state_after(first, None, "p1").keep_best()
    assert improved and kept.best == first and kept.best_params == "p1"
    for later, better in [(evaluation(2, 0.5, 2), True), (evaluation(2, 0.5, 1), True), (evaluation(2, 0.5, 3), False)]:
        state = state_after(later, first, "p2")
        kept, improved = state.keep_best()
        assert improved == better
        assert (kept.best, kept.best_params) == ((later, "p2") if better else (first, "earlier params"))
        assert state.best == first and kept.ts is state.ts and kept.last_eval == later  # the state itself stays
    assert state_after(first, None, "p").meta() == {"last_eval": first, "best_eval": None}
    assert LoopState(ts=None).meta() == {"last_eval": {}, "best_eval": None}


def test_combined_hooks_run_in_the_order_given_and_skip_missing_ones():
    calls = []
    first = Hooks(on_finish=lambda run: calls.append(("first", run)))
    second = Hooks(on_evaluation=lambda u, p: calls.append(("eval", u, p)), on_finish=lambda run: calls.append(("second", run)))
    hooks = combine(first, Hooks(), second)
    hooks.on_finish("RUN")
    hooks.on_evaluation(3, "params")
    assert calls == [("first", "RUN"), ("second", "RUN"), ("eval", 3, "params")]
    assert combine(Hooks(), Hooks()) == Hooks()
