"""Compiled flight programs: each compiled before its first call (phase "compile"), several side by side in
background threads, and a sparse flight's grown programs compiled ahead of the overflow that needs them.

XLA compiles without holding the GIL, so a compilation in a thread runs beside the main thread's tracing, another
compilation or a flight that waits on its device.
"""

from __future__ import annotations

import contextlib
import threading

import jax
import numpy as np

from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core.phases import Phases
from swarm_sim.learn import flights
from swarm_sim.task import neighbour_plan, sparse_step
from swarm_sim.task.env import SwarmEnv


class Precompiled:
    """A jax.jit function compiled once per value of its static arguments (their positions: `static`), before its
    first call and timed as phase "compile", so that a flight's phase is its run alone; or in a background thread
    (`prepare_aside`): XLA compiles without the GIL, so programs compile side by side."""

    def __init__(self, jitted, phases: Phases, static: tuple[int, ...] = (), programs: dict | None = None):
        """`programs` (static values -> compiled program) is shared with another Precompiled of the same `jitted`;
        None: this one's own."""
        self._jitted, self._phases, self._static = jitted, phases, static
        self._programs = {} if programs is None else programs
        self._aside: dict[tuple, threading.Thread] = {}

    def __call__(self, *args):
        return self.prepare(*args)(*(a for i, a in enumerate(args) if i not in self._static))

    def prepare(self, *args):
        """The program for arguments like `args` (arrays or jax.ShapeDtypeStruct), compiled now if it is not yet
        (waiting for a compilation aside is time compiling too; one that failed is done again here, where its error
        shows)."""
        key = tuple(args[i] for i in self._static)
        if key not in self._programs:
            with self._phases("compile"):
                if (thread := self._aside.pop(key, None)) is not None:
                    thread.join()
                if key not in self._programs:
                    self._programs[key] = self._jitted.lower(*args).compile()
        return self._programs[key]

    def shapes(self, *args):
        """What the function returns for `args`, as jax.ShapeDtypeStruct (traced, not compiled)."""
        return jax.eval_shape(self._jitted, *args)

    def prepare_aside(self, *args) -> None:
        """Start compiling the program for arguments like `args` in a background thread, if it is not compiled or
        under way."""
        key = tuple(args[i] for i in self._static)
        if key in self._programs or key in self._aside:
            return

        def compile_it() -> None:
            with contextlib.suppress(Exception):  # `prepare` compiles it again and raises
                self._programs[key] = self._jitted.lower(*args).compile()

        self._aside[key] = threading.Thread(target=compile_it, name="compile-aside")
        self._aside[key].start()

    def wait(self) -> None:
        """Wait for the compilations under way (a thread still compiling as the process exits aborts it)."""
        for thread in list(self._aside.values()):
            thread.join()


def compiles_ahead() -> bool:
    """Whether a sparse flight compiles grown programs ahead (`CellLists`): on an accelerator, whose host's cores idle
    while it flies; not on the CPU, where a background compilation takes cores from the flight itself."""
    return jax.devices()[0].platform != "cpu"


AHEAD_AT = 0.75
"""After a segment within capacity, every load at this share of its capacity or more starts compiling, in the
background, the program that an overflow of those capacities would grow to (`CellLists.look_ahead`)."""


def holds(scale: ScaleConfig, current: ScaleConfig, load: dict[str, int]) -> bool:
    """Whether a program of sizes `scale` can fly on from a flight at sizes `current` that overflowed with `load`:
    room for the load, and no capacity below the current one (a carry is padded to grown sizes, never cut)."""
    fields = neighbour_plan.CAPACITY_FIELDS
    return all(getattr(scale, f) >= getattr(current, f) for f in fields.values()) and all(
        getattr(scale, fields[k]) >= v for k, v in load.items()
    )


class CellLists:
    """A sparse flight's env and segment program at its current cell-list sizes, and the programs of grown sizes.

    After an overflow the sizes are `neighbour_plan.grow`'s; with `ahead`, the grown program an overflow is likely
    to need next is compiled in a background thread while segments fly (on an accelerator the host's cores idle
    meanwhile), and an overflow that its sizes hold flies with it, ready or under way, instead of waiting for a
    compilation of grow's. The sizes may differ then; every number of the flight is the same (it is exact at any
    sizes that hold it)."""

    def __init__(self, env: SwarmEnv, program, ahead: bool, phases: Phases):
        self.env, self.parts, self._program, self._ahead, self._phases = env, program(env), program, ahead, phases
        self._grown: dict[ScaleConfig, tuple[SwarmEnv, flights.FlightProgram]] = {}  # compiled ahead, or under way
        self._compile_s = 0.0  # the longest compilation a segment waited on
        self._made = [self.parts]  # every program made, to wait for what any of them still compiles aside

    def grown(self, scale: ScaleConfig) -> SwarmEnv:
        e = self.env
        return SwarmEnv(e.robots, e.scenario_fn, e.cfg, e.physics, scale=scale, shield=e.shield, obstacles=e.obstacles)

    def close(self) -> None:
        """Wait for the compilations under way."""
        for parts in self._made:
            for program in (parts.start, parts.advance, parts.finish):
                program.wait()

    def overflowed(self, load: dict[str, int], carry: flights.FlightCarry) -> flights.FlightCarry:
        """Switch to the sizes `grow` gives for `load`, or to those of a program compiled ahead that hold `load` (it
        is ready or under way: no compilation to wait for from the start); the carry resized for them."""
        scale = neighbour_plan.grow(self.env.scale, load, self.env.robots)
        fits = [s for s in self._grown if holds(s, self.env.scale, load)]
        scale = scale if scale in self._grown or not fits else fits[0]
        if scale in self._grown:
            self.env, self.parts = self._grown.pop(scale)
            self._phases.note("  over capacity ('!'): the segment again, with the program compiled ahead for it")
        else:
            with self._phases("env"):
                self.env = self.grown(scale)
                self.parts = self._program(self.env)
                self._made.append(self.parts)
            self._phases.note("  over capacity ('!'): the segment again, with room for what it needed")
        return carry.replace(state=sparse_step.resized(carry.state, scale))

    def look_ahead(self, load: dict, args: tuple, compiled: float, left: float) -> None:
        """With `ahead`: for each load near its capacity (AHEAD_AT), compile in the background the program of the
        sizes an overflow of that capacity alone would grow to; `args` are a segment's (params, carry, keys, limits),
        `compiled` the seconds it waited on a compilation and `left` those the flight will take still (estimated):
        a compilation longer than what is left of the flight would only delay its end."""
        self._compile_s = max(self._compile_s, compiled)
        if not self._ahead or left < self._compile_s:
            return
        params, carry, keys, limits = args
        for key, c in self.env.topology.capacity().items():
            if c >= self.env.robots:  # a tier of the neighbour search, which holds every robot: never over
                continue
            scale = neighbour_plan.grow(self.env.scale, {key: c + 1}, self.env.robots)
            if np.max(load[key]) >= AHEAD_AT * c and scale != self.env.scale and scale not in self._grown:
                env = self.grown(scale)
                parts = self._program(env)
                shapes = jax.eval_shape(lambda x, scale=scale: x.replace(state=sparse_step.resized(x.state, scale)), carry)
                parts.advance.prepare_aside(params, shapes, keys, limits)
                self._grown[scale] = (env, parts)
                self._made.append(parts)
                self._phases.note(f"  compiling ahead, in the background, the sizes an overflow of {key} {c} would grow to")
