"""Small file helpers shared by every writer: atomic writes of files and folders, and writable-path checks."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from swarm_sim.core.errors import UserError


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it is renamed over `path`, on any error removed.

    Readers never see half a file, and a failed write (or Ctrl-C, or SIGTERM: see interrupts.py) leaves the old file
    (if any) untouched. Only SIGKILL or a power cut can leave the hidden `.NAME.XXXXXXXX.tmp` beside `path`; delete it.
    """
    path = ensure_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it 0600; give it the mode a plain open() would
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a hidden temporary folder beside `path` (which must not exist); on success it is renamed to `path`, on any
    error (Ctrl-C and SIGTERM included) removed. Readers see no folder or the whole of it; only SIGKILL during the
    block can leave the hidden `.NAME.XXXXXXXX.tmp` folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700; give it the mode a plain mkdir would
        yield tmp
        os.rename(tmp, path)  # fails if `path` appeared meanwhile and holds anything: never merged into
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically (temporary file, then rename)."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def ensure_writable(path: str | os.PathLike) -> Path:
    """Raise UserError unless `path` is a file we can create or replace: a file is really created beside it and
    removed (permission bits do not prove writability: /proc, read-only mounts, full disks)."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path} is a folder: give a file path")
    parent = path.parent if str(path.parent) else Path(".")
    check_folder(parent, f"cannot write {path}")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    except OSError as exc:
        raise UserError(f"cannot write {path} ({exc.strerror}): choose a writable path") from None
    os.close(fd)
    os.unlink(probe)
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"cannot write {path}: permission denied; choose a writable path")
    return path


def check_distinct(outputs: dict[str, str | os.PathLike | None]) -> None:
    """Raise UserError if two of the outputs given (flag -> path; None: not asked for) name the same file: the later
    write would replace the earlier one. Paths compare resolved (./a.gif, a.gif and a link to it are one file)."""
    seen: dict[Path, str] = {}
    for flag, path in outputs.items():
        if path is None:
            continue
        resolved = Path(path).resolve()
        if resolved in seen:
            raise UserError(
                f"{seen[resolved]} and {flag} both name {path}: the second would overwrite the first; give each its own file"
            )
        seen[resolved] = flag


def check_folder(folder: Path, what: str) -> None:
    """Raise UserError (starting with `what`) unless `folder` is an existing folder: name the part of it that is a
    file, or that is missing."""
    if folder.is_dir():
        return
    for part in (folder, *folder.parents):
        if part.exists() and not part.is_dir():
            raise UserError(f"{what}: {part} is a file, not a folder; choose another path")
    raise UserError(f"{what}: folder {folder} does not exist; create it or choose another path")


def creatable_folder(folder: str | os.PathLike, what: str) -> Path:
    """`folder`, checked to be creatable: its nearest existing ancestor is a folder we can create entries in (a
    probe folder is made and removed). Nothing is left behind; the caller creates it when it is ready."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{what}: {folder} is a file, not a folder; choose another path")
    base = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
    if not base.is_dir():
        raise UserError(f"{what}: {base} is a file, not a folder; choose another path")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".swarm-sim-probe.", dir=base))
    except OSError as exc:
        raise UserError(f"{what}: cannot create folders in {base} ({exc.strerror}); choose a writable path") from None
    return folder


def read_user_text(path: Path, what: str, max_bytes: int, holds: str) -> str:
    """The text of a user's input file `path` (`what`: 'formation file', ...), or a UserError naming the problem: a
    folder, a missing file, one over `max_bytes` (it should hold `holds`), unreadable or not UTF-8."""
    if path.is_dir():
        raise UserError(f"{what} {path} is a folder: give a .csv or .json file")
    if not path.is_file():
        raise UserError(f"{what} {path} not found: give an existing .csv or .json file")
    try:
        if path.stat().st_size > max_bytes:
            raise UserError(f"{what} {path} is over {max_bytes >> 20} MiB: it should hold {holds}")
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read {what} {path} ({getattr(exc, 'strerror', None) or exc}): give a UTF-8 text file") from None


def json_safe(obj):
    """`obj` with every non-finite float as None: --json output is strict JSON, which has no NaN or Infinity."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return None if isinstance(obj, float) and not math.isfinite(obj) else obj
