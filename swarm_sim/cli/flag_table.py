"""Flags declared as data: a `Flag` names the settings field its value sets (a dotted path into a settings tree such as
{"train": TrainConfig, "swarm": SwarmConfig, ...}). From one table a command builds its parser (`add_flags`), reads
what was given (`given`) and sets it on config objects (`with_values`); `train --resume` compares the given flags with
the run's own settings through the same paths (`value_at`). A new flag is one more entry in a table.

Every flag of a table defaults to None in the parser, so a given flag can be told from a default one; the default a
help text shows is the settings tree's own ('{default}' in the help), so each default is written in one place.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

MISSING = object()
"""`value_at` of a path the tree does not hold (an algorithm without its own config has no `agent.*`)."""


@dataclass(frozen=True)
class Flag:
    """One command-line flag and the settings field it sets."""

    name: str
    """The flag as typed, '--robots'."""
    path: str
    """The field its value sets: a dotted path into the command's settings tree ('train.robots', 'swarm.graph.kind').
    It is also the parser's dest, so flags of one parser never share a path."""
    help: str
    """Help text; '{default}' shows the tree's default at `path` (a tuple comma-joined; format specs work on numbers)."""
    parse: Callable[[str], Any] | None = None
    """Parser of the value's text (cli/argtypes.py); None: the text itself."""
    choices: tuple[str, ...] | None = None
    """The values it takes (read from config, never repeated here)."""
    metavar: str | None = None
    """The value's name in the help; None: the flag's name in capitals, or the choices."""
    switch: bool = False
    """A flag without a value: given, it sets True."""
    group: str | None = None
    """Title of the help group it is listed under; None: the command's own options."""
    on_resume: bool = False
    """`train --resume` may change it (the others must match the run's settings)."""


def add_flags(parser, flags: Iterable[Flag], defaults: Mapping[str, Any] | None = None) -> dict[str | None, Any]:
    """Add each flag to `parser` (groups by title, in the order they first appear), every default None; `defaults`
    (a settings tree) fills the help's '{default}'. Returns the groups by title (None: the parser itself)."""
    groups: dict[str | None, Any] = {None: parser}
    for f in flags:
        if f.group not in groups:
            groups[f.group] = parser.add_argument_group(f.group)
        text = f.help.format(default=shown(value_at(defaults, f.path))) if defaults is not None else f.help
        if f.switch:
            groups[f.group].add_argument(f.name, dest=f.path, action="store_true", default=None, help=text)
            continue
        metavar = f.metavar or (None if f.choices else f.name[2:].replace("-", "_").upper())
        groups[f.group].add_argument(
            f.name, dest=f.path, type=f.parse, choices=f.choices, metavar=metavar, default=None, help=text
        )
    return groups


def given(args, flags: Iterable[Flag]) -> dict[str, Any]:
    """The flags given on the command line: {path: value}, in table order."""
    values = vars(args)
    return {f.path: values[f.path] for f in flags if values.get(f.path) is not None}


def under(values: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """The values below one node of the tree, their paths relative to it: under({'train.robots': 3}, 'train')."""
    head = prefix + "."
    return {p[len(head) :]: v for p, v in values.items() if p.startswith(head)}


def value_at(tree, path: str):
    """The value at a dotted path through dicts and dataclasses; MISSING where the tree holds none."""
    node = tree
    for part in path.split("."):
        if isinstance(node, Mapping):
            node = node.get(part, MISSING)
        else:
            node = getattr(node, part, MISSING)
        if node is MISSING:
            return MISSING
    return node


def with_values(node, values: Mapping[str, Any]):
    """`node` (a dataclass or a dict of them) with each dotted path set; every dataclass on the way is rebuilt with
    dataclasses.replace, so its own checks run."""
    if not values:
        return node
    nested: dict[str, dict[str, Any]] = {}
    for path, value in values.items():
        head, _, rest = path.partition(".")
        nested.setdefault(head, {})[rest] = value
    changes = {head: sub[""] if "" in sub else with_values(value_at(node, head), sub) for head, sub in nested.items()}
    return {**node, **changes} if isinstance(node, Mapping) else dataclasses.replace(node, **changes)


def shown(value) -> Any:
    """A value as flags write it: tuples comma-joined (8,16), anything else as it is."""
    return ",".join(map(str, value)) if isinstance(value, (tuple, list)) else value


def by_path(flags: Iterable[Flag]) -> dict[str, Flag]:
    return {f.path: f for f in flags}
