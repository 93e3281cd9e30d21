"""Type aliases every layer shares: arrays, scenario samplers, policies and the builders of policies."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax

Array = jax.Array
ScenarioFn = Callable[[Array], tuple[Array, Array]]
"""key -> (starts (N, dim), goals (N, dim)): one world's scenario."""
PolicyFn = Callable[[Any, Array], Array]
"""(task.env.EnvState, key) -> action (N, dim) in units of dv_max: what a rollout calls every control step."""
PolicyOf = Callable[[Any], PolicyFn]
"""params -> PolicyFn. Parameters are an argument so that one compiled program serves every set of weights (a
learned policy's Flax parameters, the reactive controller's gains, or None for go-to-goal)."""
