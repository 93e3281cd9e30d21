"""How a program that runs many times is compiled: `jit_for`.

A training update runs hundreds of times, so on the CPU it is compiled fully optimised (XLA's defaults) even where
XLA_FLAGS asks for cheap code generation, as the tests do to compile their many short programs quickly
(tests/conftest.py): there the cheap code of a 3-robot update runs about 5x slower, and full optimisation costs a few
seconds more to compile, which pays for itself after about a dozen calls. XLA's optimisation level changes speed
and at most the last bits of a float, as another CPU model does (`tools/dev/golden.py check` prints "as recorded" under
both). Without XLA_FLAGS these options are XLA's defaults, so nothing changes. Other backends compile as XLA_FLAGS says.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax

FULL_OPTIMISATION: dict[str, Any] = {
    "xla_backend_optimization_level": 3,
    "xla_llvm_disable_expensive_passes": False,
    "xla_cpu_use_fusion_emitters": True,
}
"""XLA's own defaults for the CPU options that tests/conftest.py TEST_XLA_FLAGS turns down."""
MANY_CALLS = 20
"""Calls from which a program is worth compiling fully optimised (break-even measured at about 12, 3-robot update)."""


def jit_for(fn: Callable, calls: int, **jit_kwargs) -> Callable:
    """jax.jit(fn, **jit_kwargs) for a program that will run `calls` times: with FULL_OPTIMISATION on the CPU from
    MANY_CALLS calls. Call it when the program is built, not at import: it asks JAX for the backend."""
    hot = calls >= MANY_CALLS and jax.default_backend() == "cpu"
    return jax.jit(fn, compiler_options=FULL_OPTIMISATION if hot else None, **jit_kwargs)
