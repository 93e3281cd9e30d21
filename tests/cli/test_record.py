"""Recordings through the CLI: `fly --record` passes `rerun rrd verify`, bad paths fail before flying, `view` refuses
what is not a recording, and `view --web` really serves on 127.0.0.1 only."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from swarm_sim.apps import record, viewer
from tests.conftest import assert_user_error, run_cli, subprocess_env

ROBOTS, SECONDS = 5, 5.0
LOOPBACK = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1 and ::1 as /proc/net/tcp{,6} write them
SERVE_TIMEOUT_S = 60


def swarm_sim(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return run_cli(*args, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """`swarm-sim fly --record out.rrd` run in an empty folder."""
    folder = tmp_path_factory.mktemp("fly")
    flags = ["--robots", str(ROBOTS), "--controller", "goto", "--duration", str(SECONDS)]
    return folder / "out.rrd", swarm_sim("fly", *flags, "--record", "out.rrd", cwd=folder)


def test_cli_recording_passes_rerun_verify(recorded):
    rec, done = recorded
    assert done.returncode == 0, done.stderr
    assert [p.name for p in rec.parent.iterdir()] == ["out.rrd"]  # no temporary left beside it
    assert "recording:          out.rrd  (open with: swarm-sim view out.rrd)" in done.stdout
    verify = subprocess.run(
        [record.rerun_executable(), "rrd", "verify", "out.rrd"], cwd=rec.parent, capture_output=True, text=True
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr


@pytest.mark.fast
@pytest.mark.parametrize("target", ["folder", "missing/flight.rrd"])
def test_cli_record_to_an_unwritable_path_fails_before_flying(tmp_path, target):
    (tmp_path / "folder").mkdir()
    done = swarm_sim("fly", "--robots", "3", "--controller", "goto", "--duration", "1", "--record", target, cwd=tmp_path)
    assert_user_error(done)
    assert [p.name for p in tmp_path.rglob("*")] == ["folder"]


@pytest.mark.fast
@pytest.mark.parametrize("name, content", [("missing.rrd", None), ("notes.rrd", "not a recording\n")])
def test_cli_view_rejects_what_is_not_a_recording(tmp_path, name, content):
    if content is not None:
        (tmp_path / name).write_text(content)
    assert_user_error(swarm_sim("view", name, cwd=tmp_path), name)


# ----------------------------------------------------------------------------- the web viewer, for real
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_in_use(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def listeners(ports: set[int]) -> list[tuple[str, int]]:
    """(local address in /proc hex, port) of every TCP socket listening on one of `ports`, IPv4 and IPv6."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, port = fields[1].split(":")
            if fields[3] == "0A" and int(port, 16) in ports:  # 0A: LISTEN
                found.append((address, int(port, 16)))
    return found


def group_members(pgid: int) -> list[int]:
    """Pids of live (non-zombie) processes in process group `pgid`."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) ": state, ppid, pgrp, ...
        if int(fields[2]) == pgid and fields[0] != "Z":
            members.append(int(entry.name))
    return members


def stop_group(proc: subprocess.Popen, timeout: float = 20) -> list[int]:
    """SIGTERM the process group, wait (bounded), SIGKILL what is left; returns the pids that needed SIGKILL."""
    pgid = proc.pid
    try:
        os.killpg(pgid, signal.SIGTERM)
    except ProcessLookupError:
        return []
    deadline = time.time() + timeout
    while time.time() < deadline and (proc.poll() is None or group_members(pgid)):
        time.sleep(0.2)
    stubborn = group_members(pgid)
    if stubborn or proc.poll() is None:
        try:
            os.killpg(pgid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)
    return stubborn


def test_web_view_serves_on_localhost_only_and_prints_the_url(recorded, tmp_path):
    rec, done = recorded
    assert done.returncode == 0, done.stderr
    port, grpc = free_port(), free_port()
    while grpc == port:
        grpc = free_port()
    out = (tmp_path / "view.out").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarm_sim.cli", "view", str(rec), "--web", "--port", str(port), "--grpc-port", str(grpc)],
        cwd=tmp_path,
        env=subprocess_env(),
        stdout=out,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # its own process group: the viewer it starts is stopped with it
    )
    try:
        url, deadline = None, time.time() + SERVE_TIMEOUT_S
        while time.time() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as page:
                    status = page.status
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.5)
        else:
            log = (tmp_path / "view.out").read_text()
            pytest.fail(f"the web viewer did not answer on port {port} within {SERVE_TIMEOUT_S} s (exit {proc.poll()}):\n{log}")
        assert status == 200
        printed = (tmp_path / "view.out").read_text().splitlines()[0]
        url = viewer.web_viewer_url(port, grpc)
        assert printed == f"serving {rec} at {url} (Ctrl-C to stop)"
        assert url.startswith(f"http://127.0.0.1:{port}/?url=")
        with urllib.request.urlopen(url, timeout=5) as page:  # the printed URL itself answers
            assert page.status == 200
        bound = listeners({port, grpc})
        assert {p for _, p in bound} == {port, grpc}, bound  # both servers are up (the check could fail)
        assert all(address in LOOPBACK for address, _ in bound), bound  # nothing on 0.0.0.0 or ::
    finally:
        stubborn = stop_group(proc)
        out.close()
    assert stubborn == [], f"viewer processes ignored SIGTERM: {stubborn}"
    assert group_members(proc.pid) == []
    deadline = time.time() + 10
    while time.time() < deadline and listeners({port, grpc}):
        time.sleep(0.2)
    assert listeners({port, grpc}) == []
