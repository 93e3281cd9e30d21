"""Copies of checkpoints with some of their settings changed, for the GPU jobs' fine-tunes and bare copies.

    python3 tools/gpu/edit_checkpoint.py SRC DST EDIT_JSON     # DST: SRC with EDIT_JSON's changes and an empty meta
    python3 tools/gpu/edit_checkpoint.py --bare FILE...        # FILE-bare.msgpack beside each shield-trained FILE

EDIT_JSON maps "train", "task" and "agent" to the fields to replace there ({"train": {"shield": false}}); an edited
copy starts with an empty meta (its own best from here), a bare copy keeps its file's.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from swarm_sim.learn import checkpoint

KEPT = ("params", "policy", "opt_state", "update", "key", "algorithm")


def save_edited(blob: dict, dst: Path, edit: dict, meta: dict) -> None:
    """`blob` saved to `dst` with the train, task and agent fields `edit` names replaced."""
    swarm = dataclasses.replace(blob["swarm"], task=dataclasses.replace(blob["swarm"].task, **edit.get("task", {})))
    checkpoint.save(
        dst, swarm=swarm, train=dataclasses.replace(blob["train"], **edit.get("train", {})), meta=meta,
        agent=dataclasses.replace(blob["agent"], **edit.get("agent", {})), **{k: blob[k] for k in KEPT},
    )  # fmt: skip


def main(argv: list[str]) -> None:
    if argv[0] == "--bare":
        for name in argv[1:]:
            blob = checkpoint.load(name)
            if blob["train"] is not None and blob["train"].shield and not name.endswith("-bare.msgpack"):
                dst = Path(name).with_name(Path(name).stem + "-bare.msgpack")
                save_edited(blob, dst, {"train": {"shield": False}}, blob["meta"])
        return
    src, dst, edit = argv
    Path(dst).parent.mkdir(parents=True, exist_ok=True)
    save_edited(checkpoint.load(src), Path(dst), json.loads(edit), {})


if __name__ == "__main__":
    main(sys.argv[1:])
