"""Checkpoints: msgpack files (never pickle) holding parameters, optimiser state and the configs.

Every algorithm writes the same format. A checkpoint is one msgpack map:
  format: "swarm-sim-checkpoint", version: VERSION (learn/migrations.py upgrades older files on loading),
  algorithm: its name in swarm_sim.core.registry,
  policy / swarm / train: the config dicts it was trained with, every field, agent: the algorithm's own config (or None),
  params: the Flax state dict, opt_state (optional), update, key (optional),
  meta: free-form JSON-able notes (command, metrics).
Loading checks the format and rebuilds the parameters against the policy
config, so a file whose architecture doesn't match is refused with a clear
message rather than failing later inside a jit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig, from_dict, to_dict
from swarm_sim.core import registry
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import atomic_write_bytes
from swarm_sim.learn.migrations import VERSION, check_version, migrate

FORMAT = "swarm-sim-checkpoint"
CHECKPOINT_NAME = "checkpoint.msgpack"  # the file inside a run folder


def save(
    path: str | Path,
    *,
    params,
    policy: PolicyConfig,
    swarm: SwarmConfig,
    train: TrainConfig | None = None,
    opt_state=None,
    update: int = 0,
    key=None,
    meta: dict | None = None,
    algorithm: str = "gpg",
    agent=None,
) -> Path:
    """Write one checkpoint atomically, at VERSION with every config field; the path written."""
    blob = {
        "format": FORMAT,
        "version": VERSION,
        "algorithm": algorithm,
        "agent": _plain(to_dict(agent)) if agent is not None else None,
        "policy": _plain(to_dict(policy)),
        "swarm": _plain(to_dict(swarm)),
        "train": _plain(to_dict(train)) if train is not None else None,
        "params": _to_numpy(serialization.to_state_dict(params)),
        "opt_state": _to_numpy(serialization.to_state_dict(opt_state)) if opt_state is not None else None,
        "update": int(update),
        "key": np.asarray(jax.random.key_data(key) if _is_typed_key(key) else key) if key is not None else None,
        "meta": _plain(meta or {}),
    }
    return atomic_write_bytes(path, serialization.msgpack_serialize(blob))


def load(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint map, validated; configs come back as dataclasses."""
    path = resolve(path)
    if not path.is_file():
        raise UserError(f"checkpoint {path} not found: give the path of a .msgpack policy or a run folder")
    try:
        blob = serialization.msgpack_restore(path.read_bytes())
    except Exception as exc:  # msgpack raises several types for truncated or foreign data
        raise UserError(
            f"checkpoint {path} is corrupt or truncated ({type(exc).__name__}): retrain or restore the file"
        ) from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise UserError(f"{path} is not a swarm-sim checkpoint: give a file written by 'swarm-sim train'")
    check_version(blob, path)
    try:
        blob = migrate(blob)
        blob["policy"] = from_dict(PolicyConfig, blob.get("policy"), complete=True)
        blob["swarm"] = from_dict(SwarmConfig, blob.get("swarm"), complete=True)
        blob["train"] = from_dict(TrainConfig, blob["train"], complete=True) if blob.get("train") is not None else None
        blob["agent"] = _agent_config(blob["algorithm"], blob.get("agent"))
        _check_contents(blob)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise UserError(f"checkpoint {path} is damaged or hand-edited ({exc}): retrain, or restore the file") from None
    return blob


def _check_contents(blob: dict) -> None:
    """The non-config entries have the types the loaders use, and every parameter is finite (a NaN policy flies
    nowhere and reports no collisions)."""
    if not isinstance(blob.get("params"), dict) or not blob["params"]:
        raise ValueError("no parameters")
    leaves = jax.tree_util.tree_leaves(blob["params"])
    if not all(isinstance(x, np.ndarray) and np.issubdtype(x.dtype, np.floating) for x in leaves):
        raise ValueError("parameters that are not float arrays")
    if not all(np.all(np.isfinite(x)) for x in leaves):
        raise ValueError("non-finite parameters (NaN or inf): the training that wrote it diverged")
    if not isinstance(blob.get("update"), int) or isinstance(blob["update"], bool) or blob["update"] < 0:
        raise ValueError(f"update {blob.get('update')!r} is not a count")
    if not isinstance(blob.get("meta", {}), dict):
        raise ValueError("meta is not a map")
    blob.setdefault("meta", {})
    key = blob.get("key")
    if key is not None and not (isinstance(key, np.ndarray) and key.dtype == np.uint32 and key.ndim == 1):
        raise ValueError("key is not a PRNG key")
    if blob.get("opt_state") is not None and not isinstance(blob["opt_state"], dict):
        raise ValueError("opt_state is not a map")


def _agent_config(algorithm: str, data):
    if algorithm not in registry.ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}")
    cls = registry.ALGORITHMS[algorithm].config
    return from_dict(cls, data, complete=True) if cls is not None else None


def check_algorithm(blob: dict, algorithm: str, path) -> None:
    """A checkpoint of one algorithm loaded as another is a UserError."""
    if blob["algorithm"] != algorithm:
        raise UserError(
            f"checkpoint {path} was trained with --algo {blob['algorithm']}, not {algorithm}: pass --algo {blob['algorithm']}"
        )


def restore_params(blob: dict, template):
    """Parameters from a loaded checkpoint, shaped like `template` (arrays, or the ShapeDtypeStructs of jax.eval_shape:
    only its shapes are read); a mismatch is a UserError."""
    want = jax.tree_util.tree_map(np.shape, serialization.to_state_dict(template))
    got = jax.tree_util.tree_map(np.shape, blob["params"])
    if want != got:
        raise UserError(
            "checkpoint architecture does not match the flags (layers, widths, hops or planar/3-D): "
            "drop the architecture flags to use the checkpoint's own, or train a new policy"
        )
    return serialization.from_state_dict(template, jax.tree_util.tree_map(np.asarray, blob["params"]))


def restore_opt_state(blob: dict, template):
    """The optimiser state of a loaded checkpoint, shaped like `template`; a mismatch is a UserError."""
    if blob.get("opt_state") is None:
        return template
    want = jax.tree_util.tree_map(np.shape, serialization.to_state_dict(template))
    got = jax.tree_util.tree_map(np.shape, blob["opt_state"])
    if want != got:
        raise UserError("checkpoint optimiser state does not match this algorithm's: the file is damaged or hand-edited; retrain")
    return serialization.from_state_dict(template, blob["opt_state"])


def _plain(obj):
    """JSON-able values only (tuples become lists), which msgpack can store."""
    return json.loads(json.dumps(obj))


def resolve(path: str | Path) -> Path:
    """A checkpoint file, or the checkpoint inside a run folder."""
    path = Path(path)
    return path / CHECKPOINT_NAME if path.is_dir() else path


def _to_numpy(tree):
    return jax.tree_util.tree_map(np.asarray, tree)


def _is_typed_key(key) -> bool:
    return hasattr(key, "dtype") and jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
