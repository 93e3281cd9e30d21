"""The CLI tests' shared programs: `train` through main(argv) builds its Agent once per setting in the test process."""

from __future__ import annotations

import functools

import pytest


@pytest.fixture(autouse=True, scope="module")
def one_agent_per_setting():
    """`swarm-sim train` calls learn/agents/common.build_agent once per command; in this process a module's commands
    often train the same settings (a run, its --resume, a --stop-after beside the same run trained straight). The same
    settings get the same Agent object here, so jax.jit finds the update and evaluator it traced for the earlier
    command instead of tracing and lowering them again, as `swarm-sim eval` shares them across its runs
    (experiments/runner.py agent_and_update). An Agent is frozen and its functions pure: a command's numbers are
    those of a fresh build. Settings that do not hash, or come by keyword, build afresh."""
    from swarm_sim.learn.agents import common

    build = common.build_agent

    @functools.lru_cache(maxsize=32)
    def cached(*args):
        return build(*args)

    @functools.wraps(build)
    def build_agent(*args, **kwargs):
        try:
            hash(args)
        except TypeError:
            return build(*args, **kwargs)
        return build(*args, **kwargs) if kwargs else cached(*args)

    common.build_agent = build_agent
    yield
    common.build_agent = build
