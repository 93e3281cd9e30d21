"""SIGTERM treated like Ctrl-C: what `timeout`, schedulers and `kill PID` send stops a command the same clean way.

`install()` (the CLI calls it first) makes SIGTERM raise `Terminated`, a KeyboardInterrupt, in the main thread, so
every `except KeyboardInterrupt` and `finally` runs for it as for Ctrl-C: training saves a checkpoint, atomic writes
remove their temporary file, the viewer ends its child. Python runs the handler between bytecodes, so a signal that
arrives during one long compiled call (a JAX compilation, a jitted update) takes effect when that call returns.
SIGKILL cannot be caught: what it can leave behind is documented where files are written (io_utils, trainer).

The raise alone can be lost: Python may run the handler inside a callback that reports and drops exceptions (a gc
callback, such as JAX's `_xla_gc_callback`: "Exception ignored in ..."), and the command then runs on. So the handler
also records the signal, and `check()`, called where a long command can stop cleanly (between training updates,
between flight groups), raises it again: a SIGTERM always stops the command, at the latest at the next check; and
`received()` tells an error that a SIGTERM caused from another (the trainer saves its checkpoint for both). JAX's
distributed runtime installs its own SIGTERM handler (its preemption notifier) in `jax.distributed.initialize`;
`install()` is called again after it (learn/distributed.py).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived; `exit_code` is the shell's convention for a process ended by that signal (128 + 15)."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signum}")
        self.exit_code = 128 + signum


_received: list[int] = []  # the SIGTERM received since install(), if any: check() raises it again


def _raise_terminated(signum: int, frame) -> None:
    _received[:] = [signum]
    raise Terminated(signum)


def install() -> None:
    """SIGTERM raises Terminated from now on (main thread only: Python delivers signals there); forgets a SIGTERM
    received before (an earlier command of the same process, in tests)."""
    if threading.current_thread() is threading.main_thread():
        _received.clear()
        signal.signal(signal.SIGTERM, _raise_terminated)


def check() -> None:
    """Raise Terminated if a SIGTERM arrived since install(): again, in case its first raise was dropped."""
    if _received:
        raise Terminated(_received[0])


def received() -> bool:
    """Did a SIGTERM arrive since install()? Also when its raise came out as another error: raised inside a host
    callback that compiled code calls (the ORCA teacher's `jax.pure_callback`), Terminated reaches the caller as
    JAX's runtime error, which no `except KeyboardInterrupt` catches."""
    return bool(_received)


def exit_code(exc: KeyboardInterrupt) -> int:
    """130 for Ctrl-C, 143 for SIGTERM."""
    return getattr(exc, "exit_code", 130)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (a second Ctrl-C must not cut the checkpoint being saved); a
    signal that arrived meanwhile is raised again on exit. Done with Python-level handlers, not the signal mask: in a
    process with other threads (JAX's) the kernel may hand the signal to any thread that does not block it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if pending:
            signal.raise_signal(pending[0])
