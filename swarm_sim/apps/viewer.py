"""`swarm-sim view`: recordings opened in the Rerun viewer, native or web, as a child process that never outlives us.

The viewer binary runs in its own process group with ports picked free (or given and checked), bound to 127.0.0.1;
`--web` serves the web viewer without opening a browser unless asked. Every way out of `view` (the viewer exits, an
exception, Ctrl-C, SIGTERM; on Linux even SIGKILL, through the parent-death signal) ends the viewer and frees both
ports. Imports no JAX: `view` starts in a fraction of a second.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

from swarm_sim.core.errors import UserError

RRD_MAGIC = b"RRF2"
"""First bytes of every .rrd file Rerun 0.41 writes."""
WEB_PORT = 9090
"""The web viewer's HTTP port unless it is taken or --port says otherwise."""
CHILD_GRACE_S = 5.0
"""Seconds the viewer gets to exit after SIGTERM before it is killed."""


def view(
    path: str | os.PathLike | list,
    web: bool = False,
    port: int | None = None,
    grpc_port: int | None = None,
    open_browser: bool = False,
) -> int:
    """Open recordings in the Rerun viewer (native window, or the web viewer served on 127.0.0.1), one or a list of
    them side by side (a training run's training.rrd and its evaluation flights); returns the viewer's exit code.
    Ports left out are picked free (the web viewer's prefers WEB_PORT); a given port in use is a UserError.
    The viewer is a child in its own process group, ended on every way out: return, exception, Ctrl-C, SIGTERM (and,
    on Linux, SIGKILL of this process, through the kernel's parent-death signal)."""
    paths = [Path(p) for p in (path if isinstance(path, list | tuple) else [path])]
    for p in paths:
        check_recording(p)
    named = " ".join(str(p) for p in paths)
    if not web and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UserError(f"no display for the native viewer (DISPLAY is not set): run 'swarm-sim view {named} --web' instead")
    # The viewer also starts a gRPC server, which Rerun binds to 0.0.0.0 unless told otherwise.
    grpc = free_port(grpc_port, "--grpc-port")
    command = [str(rerun_executable()), *map(str, paths), "--bind", "127.0.0.1", "--port", str(grpc)]
    if web:
        http = free_port(port, "--port", preferred=WEB_PORT if grpc != WEB_PORT else None)  # --grpc-port 9090 has it
        # --serve-web hosts the viewer without opening a browser; --web-viewer also opens one (on this machine)
        command += ["--web-viewer" if open_browser else "--serve-web", "--web-viewer-port", str(http)]
        print(f"serving {named} at {web_viewer_url(http, grpc)} (Ctrl-C to stop)", flush=True)
    return run_child(command)


def free_port(requested: int | None, flag: str, preferred: int | None = None) -> int:
    """`requested` if nothing listens on 127.0.0.1 there (else a UserError); without one, `preferred` if free, else any
    free port. (Another program may still take a port between this check and the viewer binding it.)"""
    if requested is not None:
        if not _port_free(requested):
            raise UserError(f"port {requested} on 127.0.0.1 is in use (another viewer?): pass another {flag}, or leave it out")
        return requested
    if preferred is not None and _port_free(preferred):
        return preferred
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a port in TIME_WAIT is free; a listener is not
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def run_child(command: list[str]) -> int:
    """Run `command` in a new process group until it exits; on any way out of here, end the whole group."""
    proc = subprocess.Popen(command, start_new_session=True, preexec_fn=_die_with_parent())
    try:
        return proc.wait()
    finally:
        if proc.poll() is None:
            _signal_group(proc, signal.SIGTERM)
            try:
                proc.wait(timeout=CHILD_GRACE_S)
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                proc.wait()


def _signal_group(proc: subprocess.Popen, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signum)


def _die_with_parent():
    """A preexec function that, on Linux, asks the kernel for SIGTERM to the child when its parent dies (even by
    SIGKILL); None elsewhere. libc is loaded here, before the fork: the child only makes the one call."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        prctl = ctypes.CDLL("libc.so.6", use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    PR_SET_PDEATHSIG = 1
    return lambda: prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))


def check_recording(path: Path) -> None:
    """Raise UserError unless `path` is a readable Rerun recording."""
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "is not a regular file" if path.exists() else "does not exist"
        raise UserError(f"cannot open {path}: it {what}; give a .rrd file written by 'swarm-sim fly --record' or 'train'")
    with path.open("rb") as f:
        magic = f.read(len(RRD_MAGIC))
    if magic != RRD_MAGIC:
        raise UserError(f"{path} is not a Rerun recording (no RRF2 header); give a .rrd file written by swarm-sim")


def rerun_executable() -> Path:
    """The Rerun viewer binary that came with this interpreter's rerun-sdk. The binary itself, not the `rerun` script:
    that script runs the binary as its own child, which would outlive the script when it is killed."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if binary.is_file():
            return binary
    except ImportError:
        pass
    beside_python = Path(sys.executable).parent / "rerun"
    found = beside_python if beside_python.is_file() else shutil.which("rerun")
    if not found:
        raise UserError("cannot find the 'rerun' executable: reinstall rerun-sdk (pip install rerun-sdk==0.41.0)")
    return Path(found)


def web_viewer_url(port: int, grpc_port: int) -> str:
    return f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
