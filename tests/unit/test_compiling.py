"""jit_for: programs that run many times compile fully optimised on the CPU, the rest as XLA_FLAGS says, with the
same numbers either way up to float32 rounding."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.core import compiling


def test_only_programs_that_run_many_times_get_full_optimisation(monkeypatch):
    seen = []
    monkeypatch.setattr(compiling.jax, "jit", lambda fn, compiler_options=None, **kw: seen.append(compiler_options) or fn)
    compiling.jit_for(jnp.sin, compiling.MANY_CALLS - 1)
    compiling.jit_for(jnp.sin, compiling.MANY_CALLS)
    assert seen == [None, compiling.FULL_OPTIMISATION]


def test_both_compilations_give_the_same_numbers():
    def f(x):
        return jnp.cumsum(jnp.tanh(x @ x.T), axis=0)

    x = jax.random.normal(jax.random.PRNGKey(0), (16, 8))
    cheap, full = compiling.jit_for(f, 1)(x), compiling.jit_for(f, compiling.MANY_CALLS)(x)
    np.testing.assert_allclose(np.asarray(cheap), np.asarray(full), rtol=1e-5, atol=1e-6)  # fused differently
