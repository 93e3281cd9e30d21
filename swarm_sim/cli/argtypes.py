"""Command-line value parsers of every flag: each rejects bad text with a one-line message (argparse's error)."""

from __future__ import annotations

import argparse
import math

from swarm_sim.core.limits import MAX_SEED


def int_at_least(minimum: int, maximum: int | None = None, beyond=None):
    """Parser of an integer >= minimum ('a positive integer' for minimum 1), and <= maximum if given; `beyond(value)`
    (if given) says what a value over the maximum would cost, after the message."""
    what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
    if maximum is not None:
        what = f"an integer from {minimum:,} to {maximum:,}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            cost = f" ({beyond(value)})" if beyond is not None and value > maximum else ""
            raise argparse.ArgumentTypeError(f"expected {what}, got {value:,}{cost}")
        return value

    return parse


def _number(text: str, what: str, wanted: str, ok) -> float:
    """`text` as a finite float for which ok(value) holds: 'expected {what}' for text that is no number, 'expected
    {wanted}' for one out of range (inf and nan always are)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {text}")
    return value


def finite_float(text: str) -> float:
    """A finite number: inf and nan are mistakes, not values."""
    return _number(text, "a number", "a finite number", lambda v: True)


def positive_float(text: str) -> float:
    return _number(text, "a positive number", "a positive finite number", lambda v: v > 0)


def fraction(text: str) -> float:
    """A number in [0, 1]."""
    return float_in(0.0, 1.0)(text)


def float_in(low: float, high: float, include_high: bool = True):
    """Parser of a finite number from low to high (high itself excluded unless include_high)."""
    upto = "to" if include_high else "up to but not"

    def parse(text: str) -> float:
        value = finite_float(text)
        if not (low <= value <= high) or (value == high and not include_high):
            raise argparse.ArgumentTypeError(f"expected a number from {low:g} {upto} {high:g}, got {text}")
        return value

    return parse


def float_range(low: float, high: float):
    """Parser of 'LO,HI': two finite numbers with low <= LO <= HI <= high (a range to draw from uniformly)."""

    def parse(text: str) -> tuple[float, float]:
        parts = text.split(",")
        if len(parts) != 2:
            raise argparse.ArgumentTypeError(f"expected LO,HI (two numbers from {low:g} to {high:g}), got {text!r}")
        lo, hi = (float_in(low, high)(part.strip()) for part in parts)
        if lo > hi:
            raise argparse.ArgumentTypeError(f"expected LO <= HI, got {text!r}")
        return lo, hi

    return parse


def int_in(low: int, high: int):
    """Parser of an integer from low to high."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected an integer from {low} to {high}, got {value}")
        return value

    return parse


def seed(text: str) -> int:
    """A seed from 0 to MAX_SEED."""
    value = int_at_least(0)(text)
    if value > MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a seed from 0 to {MAX_SEED}, got {value}")
    return value


def port(text: str) -> int:
    value = int_at_least(1)(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 1 to 65535, got {value}")
    return value


def positive_float_at_most(maximum: float):
    """Parser of a positive finite number <= maximum."""

    def parse(text: str) -> float:
        value = positive_float(text)
        if value > maximum:
            raise argparse.ArgumentTypeError(f"expected a positive number up to {maximum:g}, got {text}")
        return value

    return parse


def int_list(minimum: int, maximum: int | None = None, unique: bool = True, ascending: bool = False):
    """Parser of comma-separated integers from minimum (to maximum, if given); an empty item (4,,8) is refused, a typo
    more likely than a list of two. With `unique`, duplicates are dropped (order kept): a list of seeds or sizes, not
    of layer widths, where 32,32 means two layers. With `ascending`, a list out of order is refused (sizes trained
    smallest first)."""
    bounds = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"

    def parse(text: str) -> tuple[int, ...]:
        items = text.split(",")
        if any(not v.strip() for v in items):
            raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r} with an empty item")
        try:
            values = tuple(int(v) for v in items)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
        if min(values) < minimum or (maximum is not None and max(values) > maximum):
            raise argparse.ArgumentTypeError(f"expected comma-separated integers {bounds}, got {text!r}")
        if ascending and list(values) != sorted(values):
            shown = ",".join(map(str, sorted(dict.fromkeys(values))))
            raise argparse.ArgumentTypeError(f"expected the integers smallest first, got {text!r}: write {shown}")
        return tuple(dict.fromkeys(values)) if unique else values

    return parse


def shard(text: str) -> tuple[int, int]:
    """Parser of 'I/N' with 0 <= I < N: the I-th of N parts."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected I/N, for example 0/4, got {text!r}") from None
    if not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"expected I/N with 0 <= I < N, got {text!r}")
    return i, n


def address_or_auto(text: str) -> str:
    """'HOST:PORT' (a port from 1 to 65535) or 'auto'."""
    if text == "auto":
        return text
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT (for example 10.0.0.1:12345) or auto, got {text!r}")
    port(port_text)
    return text


def names(text: str) -> tuple[str, ...]:
    """Parser of a comma-separated list of names (empty items dropped; at least one)."""
    items = tuple(t.strip() for t in text.split(",") if t.strip())
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def name_list(choices: tuple[str, ...]):
    """Parser of comma-separated names from `choices`, duplicates dropped (order kept)."""

    def parse(text: str) -> tuple[str, ...]:
        items = tuple(v.strip() for v in text.split(",") if v.strip())
        bad = [n for n in items if n not in choices]
        if not items or bad:
            raise argparse.ArgumentTypeError(f"expected comma-separated names from {', '.join(choices)}, got {text!r}")
        return tuple(dict.fromkeys(items))

    return parse


def one_of(choices: tuple[str, ...]):
    """Parser of one name from `choices` (argparse's `choices` with this module's message)."""

    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"expected one of {', '.join(choices)}, got {text!r}")
        return text

    return parse
