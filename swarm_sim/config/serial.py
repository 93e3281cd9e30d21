"""Config dataclasses to and from JSON-ready dicts (config.json, checkpoints), with a field's type checked on the way
in."""

from __future__ import annotations

import dataclasses

from swarm_sim.config.airframe import AirframeConfig, RandomisationConfig
from swarm_sim.config.drone import DroneConfig, QuadrotorConfig
from swarm_sim.config.obstacles import SensingConfig
from swarm_sim.config.swarm import GraphConfig, PolicyConfig, SwarmConfig, TaskConfig, TrainConfig


def to_dict(cfg) -> dict:
    """A JSON-ready dict of a config dataclass (tuples become lists)."""
    return dataclasses.asdict(cfg)


def from_dict(cls, data: dict, *, complete: bool = False):
    """Rebuild a (possibly nested) config dataclass from `to_dict` output; unknown keys, or a value of the wrong type
    (a string for a number, a number for a list, null for a section), are a ValueError. `complete`: so is a missing
    field (a checkpoint holds every field of its version); otherwise it takes its default."""
    if not isinstance(data, dict):
        raise ValueError(f"{cls.__name__} should be a map of fields, not {type(data).__name__}")
    kwargs = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    missing = [name for name in fields if name not in data]
    if complete and missing:
        raise ValueError(f"{cls.__name__} lacks field {missing[0]!r}")
    for key, value in data.items():
        if key not in fields:
            raise ValueError(f"unknown field {key!r} for {cls.__name__}")
        ftype = fields[key].type
        ftype = ftype if isinstance(ftype, str) else getattr(ftype, "__name__", str(ftype))
        sub = _DATACLASSES.get(ftype)
        if sub is not None:
            kwargs[key] = from_dict(sub, value, complete=complete)
        else:
            kwargs[key] = _typed(f"{cls.__name__}.{key}", ftype, value)
    return cls(**kwargs)


def _typed(name: str, ftype: str, value):
    """`value` if it has the field's type (an int is a float too; tuples arrive as lists), else a ValueError."""
    import math

    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    checks = {
        "int": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "float": number,
        "bool": lambda v: isinstance(v, bool),
        "str": lambda v: isinstance(v, str),
        "tuple[int, ...]": lambda v: (
            isinstance(v, (list, tuple)) and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
        ),
        "tuple[float, ...]": lambda v: isinstance(v, (list, tuple)) and all(number(x) for x in v),
    }
    if ftype in checks and not checks[ftype](value):
        raise ValueError(f"{name} should be {ftype}, not {value!r}"[:200])
    return tuple(value) if isinstance(value, list) else value


# the sections nested in other configs (the algorithms' own, in config/agents.py, are never nested)
_DATACLASSES = {
    c.__name__: c
    for c in (
        DroneConfig,
        TaskConfig,
        GraphConfig,
        PolicyConfig,
        TrainConfig,
        SwarmConfig,
        QuadrotorConfig,
        RandomisationConfig,
        AirframeConfig,
        SensingConfig,
    )
}
