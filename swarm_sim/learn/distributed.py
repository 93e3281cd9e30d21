"""Several processes, one run: start-up through `jax.distributed`, who writes, and a check that all processes agree.

Every process runs the same command and builds the same program; `parallel.world_mesh` then spans every device of
every process, so the world axis and the gradient all-reduce cross processes (XLA's collectives: Gloo on the CPU,
NCCL on GPUs). `Processes.writer` (process 0) is the only one that writes files or prints progress.

Start-up (`request_of`, then `start`) takes `--coordinator HOST:PORT --num-processes P --process-id I`, or
`--coordinator auto`: the three from the launcher's environment as `jax.distributed.initialize` detects it (Slurm's
srun: SLURM_NTASKS, SLURM_PROCID, SLURM_STEP_NODELIST, SLURM_JOB_ID; Open MPI's mpirun: OMPI_COMM_WORLD_*). Nothing is
left to wait forever: a process other than 0 first waits at most `--coordinator-timeout` s for the coordinator's port to
accept connections, then `jax.distributed.initialize` gets the same timeout for all processes to register.

`agreed` runs the settings step on every process and compares the outcome with one small collective: a process
that failed, or settings that differ, stop every process with the same one-line error (no process stays behind
waiting for a collective the others never reach).

jaxlib 0.9.2 ends the process from C++ (a fatal log, exit by SIGABRT) when registering with the coordinator fails.
Passing the client a Python `missed_heartbeat_callback` makes that failure raise in Python instead, which is the only
way to give a one-line error there; JAX's public `initialize` has no argument for it, so `_connect` wraps the
client factory that `jax._src.distributed` calls, for the duration of the call. Both private names are pinned by
jax==0.9.2 and exercised by tests/integration/test_distributed.py.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from swarm_sim.core import interrupts
from swarm_sim.core.errors import UserError

T = TypeVar("T")
DEFAULT_TIMEOUT_S = 300  # as jax.distributed.initialize's own default
MESSAGE_BYTES = 512  # a failed process's error, shared with the others through the agreement collective


@dataclass(frozen=True)
class Processes:
    """This process's place in the run: `count` processes, this one `index`; process 0 writes."""

    count: int = 1
    index: int = 0
    coordinator: str | None = None

    @property
    def writer(self) -> bool:
        """Does this process write the run's files and print progress (only process 0 does)."""
        return self.index == 0


ONE = Processes()


@dataclass(frozen=True)
class Request:
    """What the flags (or the launcher's environment) asked for, before connecting."""

    coordinator: str
    count: int
    index: int
    local_device_ids: list[int] | None
    timeout_s: int


def request_of(
    coordinator: str | None, count: int | None, index: int | None, timeout_s: int = DEFAULT_TIMEOUT_S, devices: int | None = None
) -> Request | None:
    """The validated request of the multi-process flags (--coordinator, --num-processes, --process-id,
    --coordinator-timeout; `devices` the run's --devices); None for a plain one-process run."""
    if coordinator is None:
        if count is not None or index is not None:
            raise UserError("--num-processes and --process-id need --coordinator HOST:PORT (or --coordinator auto)")
        return None
    local_ids = None
    if coordinator == "auto":
        coordinator, count, index, local_ids = detected(count, index, timeout_s)
    elif count is None or index is None:
        raise UserError(f"--coordinator {coordinator} needs --num-processes P and --process-id I (or --coordinator auto)")
    if index >= count:
        raise UserError(f"--process-id {index} is not below --num-processes {count}: number processes from 0 to {count - 1}")
    if devices is not None and count > 1:
        raise UserError("--devices limits one process's devices: with several processes every device is used; drop it")
    return Request(coordinator, count, index, local_ids, timeout_s)


def detected(count: int | None, index: int | None, timeout_s: int):
    """(coordinator, count, index, local device ids) from the launcher's environment, by JAX's own detection."""
    from jax._src import clusters

    found = clusters.ClusterEnv.auto_detect_unset_distributed_params(None, count, index, None, None, timeout_s)
    if None in found[:3]:
        raise UserError(
            "--coordinator auto found no cluster launcher (JAX reads Slurm's variables under srun and Open MPI's "
            "under mpirun): launch with srun or mpirun, or pass --coordinator HOST:PORT --num-processes P --process-id I"
        )
    return found


def start(request: Request | None) -> Processes:
    """Join the run `request_of` validated (before anything touches a JAX device); ONE for a one-process run."""
    if request is None:
        return ONE
    host, port = request.coordinator.rsplit(":", 1)
    host = host.strip("[]")  # an IPv6 address in brackets
    if request.index == 0:
        check_port_free(int(port))
    else:
        wait_for_coordinator(host, int(port), request)
    _connect(request)
    import jax

    return Processes(jax.process_count(), jax.process_index(), request.coordinator)


def check_port_free(port: int) -> None:
    """Process 0 hosts the coordinator: its port must be free here (else gRPC logs and JAX fails less clearly)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as gRPC binds: a port in TIME_WAIT is free
        try:
            s.bind(("", port))
        except OSError as exc:
            raise UserError(f"port {port} on this host is taken ({exc.strerror}): choose another --coordinator port") from None


def wait_for_coordinator(host: str, port: int, request: Request) -> None:
    """Wait until process 0's coordinator accepts connections, at most the timeout."""
    deadline = time.monotonic() + request.timeout_s
    while True:
        try:
            socket.create_connection((host, port), timeout=min(2.0, request.timeout_s)).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise UserError(
                    f"process {request.index} of {request.count} could not reach the coordinator {host}:{port} "
                    f"within {request.timeout_s} s: start process 0 with the same --coordinator, check the host and "
                    "port, or raise --coordinator-timeout"
                ) from None
            time.sleep(0.25)


def _connect(request: Request) -> None:
    """jax.distributed.initialize with a timeout, its failure a one-line error (module docstring: why the wrapper)."""
    import jax
    from jax._src import distributed as jax_distributed

    factory = jax_distributed._jax

    class ClientWithCallback:
        def __getattr__(self, name):
            return getattr(factory, name)

        def get_distributed_runtime_client(self, *args, **kwargs):
            return factory.get_distributed_runtime_client(*args, missed_heartbeat_callback=_lost_contact, **kwargs)

    jax_distributed._jax = ClientWithCallback()
    try:
        jax.distributed.initialize(
            request.coordinator,
            request.count,
            request.index,
            local_device_ids=request.local_device_ids,
            cluster_detection_method="deactivate",  # explicit values stay as given (auto ones are resolved already)
            initialization_timeout=request.timeout_s,
            shutdown_timeout_seconds=request.timeout_s,
        )
    except Exception:  # the runtime raises RuntimeError or JaxRuntimeError with C++ text
        who = "hosts it" if request.index == 0 else f"is process {request.index}"
        _exit_at_once(
            f"not all {request.count} processes joined through the coordinator {request.coordinator} within "
            f"{request.timeout_s} s (this process {who}): start all of them with the same --coordinator and "
            "--num-processes and distinct --process-id, or raise --coordinator-timeout"
        )
    finally:
        jax_distributed._jax = factory
    interrupts.install()  # initialize installed JAX's preemption notifier as the SIGTERM handler: take it back


def _lost_contact(status) -> None:
    """The client's error callback (a later jaxlib calls it; 0.9.2 cannot pass it the status and raises instead)."""
    _exit_at_once(f"the distributed run failed ({str(status).splitlines()[0]}): another process stopped; see its output")


def _exit_at_once(message: str) -> None:
    """One line, exit 2, now: after a failed connect, JAX's client logs C++ errors when it is shut down or freed."""
    sys.stdout.flush()
    print(f"swarm-sim: error: {message}", file=sys.stderr, flush=True)
    os._exit(2)


def agreed(processes: Processes, prepare: Callable[[], T], settings_of: Callable[[T], dict[str, Any]]) -> T:
    """prepare() on every process, then one check that every process succeeded with the same settings_of(result).

    A UserError in any process stops every process with a one-line error (the failed one's own message).
    """
    if processes.count == 1:
        return prepare()
    try:
        value, failure = prepare(), ""
    except UserError as exc:
        value, failure = None, str(exc) or "a user error"
    settings = flat_settings(settings_of(value)) if not failure else {}
    check_agreement(processes, failure, settings)
    return value


def flat_settings(tree: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """{'train.worlds': '8', ...}: every leaf of nested dicts as JSON text, under its dotted path."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flat_settings(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = json.dumps(value, sort_keys=True)
    return out


def check_agreement(processes: Processes, failure: str, settings: dict[str, str]) -> None:
    """Two small all-gathers: (failure message, digest of the setting names), then one digest per setting."""
    import numpy as np

    names = sorted(settings)
    header = np.zeros(MESSAGE_BYTES + 32, np.uint8)
    message = failure.encode()[:MESSAGE_BYTES]
    header[: len(message)] = np.frombuffer(message, np.uint8)
    header[MESSAGE_BYTES:] = np.frombuffer(digest("\n".join(names)), np.uint8)
    rows = gather(header)
    for i, row in enumerate(rows):
        if row[:MESSAGE_BYTES].any():
            if failure:
                raise UserError(failure)
            text = bytes(row[:MESSAGE_BYTES]).rstrip(b"\0").decode(errors="replace")
            raise UserError(f"process {i} stopped: {text}")
    if (rows[:, MESSAGE_BYTES:] != rows[0, MESSAGE_BYTES:]).any():
        raise UserError("the processes run different swarm-sim versions (their settings differ in kind): install one")
    values = gather(np.stack([np.frombuffer(digest(settings[n])[:8], np.uint8) for n in names]))
    differ = [n for j, n in enumerate(names) if (values[:, j] != values[0, j]).any()]
    if differ:
        other = next(i for i in range(processes.count) if (values[i] != values[0]).any())
        raise UserError(
            f"the processes disagree on settings: process {other} has another {', '.join(differ[:4])} than process 0: "
            "start every process with the same flags and the same files"
        )


def digest(text: str) -> bytes:
    return hashlib.sha256(text.encode()).digest()


def gather(local):
    """This process's array stacked with every other's (the same shape everywhere), as NumPy."""
    import numpy as np
    from jax.experimental import multihost_utils

    try:
        return np.asarray(multihost_utils.process_allgather(local))
    except ValueError as exc:  # its global mesh needs as many devices in each process
        raise UserError(f"every process needs the same number of devices ({exc}): make them alike") from None


def file_digest(path) -> str | None:
    """sha256 of a file's bytes (None if absent): resumed processes must read the same checkpoint."""
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except FileNotFoundError:
        return None


def barrier(processes: Processes, name: str) -> None:
    """Every process waits here for all the others (a process that dies ends the rest through JAX's heartbeats)."""
    if processes.count > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)
