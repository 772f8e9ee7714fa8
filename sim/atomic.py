"""Files: whole-or-nothing writes (a reader, or a resumed run, never sees half a file), and the
reading of a user's text files with one-line errors.

Every writer goes through a temporary file in the target's own folder (a rename
is only atomic within one file system), fsyncs it, renames it onto the target
and fsyncs the folder so the rename itself survives a power cut. A bottom-layer
utility: it imports nothing from ``sim``.
"""

from __future__ import annotations

import errno
import json
import os
import select
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

__all__ = [
    "atomic_path",
    "read_user_text",
    "write_all_atomically",
    "write_atomically",
    "write_json_atomically",
]

MACHINE_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO}
)
"""OSErrors of the machine, not of safpick: a full disk or quota, a read-only or unwritable folder, a
failing device."""

# Errors meaning "this platform or file system cannot fsync a folder", not "the disk failed".
_NO_FOLDER_FSYNC = {errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EBADF, errno.EISDIR}


def write_atomically(path: Path | str, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` whole or not at all; returns the path.

    Creates the parent folder. On failure the temporary file is removed and the
    ``OSError`` propagates: the caller decides how to report it.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = _make_temp(path)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        _commit(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_all_atomically(files: Iterable[tuple[Path | str, str | bytes]]) -> list[Path]:
    """Several files that belong together (a model and its meshes), all of them or none.

    Each is written and fsynced to a temporary beside it first; only once every one is on the
    disk are they renamed onto their names (renames need no space; one failing half-way, which
    would leave some renamed, is the case this cannot cover). On failure the temporaries are
    removed, the files they would have replaced are left as they were, and the ``OSError``
    propagates with ``filename`` the file that failed."""
    staged: list[tuple[Path, Path]] = []
    try:
        for path, data in files:
            path = Path(path)
            try:
                fd, tmp = _make_temp(path)
                staged.append((Path(tmp), path))
                with os.fdopen(fd, "wb") as handle:
                    handle.write(data.encode("utf-8") if isinstance(data, str) else data)
                    handle.flush()
                    os.fsync(handle.fileno())
            except OSError as exc:
                exc.filename = str(path)
                raise
        for tmp, path in staged:
            _commit(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    return [path for _, path in staged]


def write_json_atomically(path: Path | str, payload: object) -> Path:
    """``payload`` as the sweep's run-file JSON (indent 1, sorted keys, final newline)."""
    return write_atomically(path, json.dumps(payload, indent=1, sort_keys=True) + "\n")


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """A temporary path for writers that want a file name, renamed onto ``path`` on success.

    The path is ``<folder>/.<name>.<random>/<name>``: a fresh hidden folder beside
    the target holding a file of the target's very name, so writers that pick
    the format from the suffix (matplotlib's ``savefig``) or record the file name
    in the file (``torch.save`` names its zip archive's root after it) write the
    same bytes as they would to ``path`` itself. A writer that leaves no file
    there (a replay with nothing to record) commits nothing. On an exception
    the temporary folder is removed and the exception re-raised; in both cases
    ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    tmp = folder / path.name
    try:
        yield tmp
        if tmp.exists():
            _fsync_file(tmp)
            _commit(tmp, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _make_temp(path: Path) -> tuple[int, str]:
    """A fresh hidden file beside ``path`` (its folder created): ``.<name>.<random>.tmp``.

    Not ending in the target's suffix, so a ``*.json`` glob over the folder never sees it.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    return tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")


def _commit(tmp: Path, path: Path) -> None:
    """Give ``tmp`` the mode a plain ``open()`` would, rename it onto ``path``, fsync the folder."""
    os.chmod(tmp, _open_mode(path))
    os.replace(tmp, path)
    _fsync_folder(path.parent)


def _open_mode(path: Path) -> int:
    """The mode ``open(path, "w")`` leaves: an existing file keeps its own, a new one 0o666 less umask.

    mkstemp makes its files private (0600), which would surprise anyone sharing the results.
    """
    try:
        if path.is_file():
            return path.stat().st_mode & 0o7777
    except OSError:
        pass
    return 0o666 & ~_umask()


def _umask() -> int:
    """The process umask, read without changing it where Linux allows (os.umask alone must set it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def _fsync_file(path: Path) -> None:
    """Flush a file another writer closed (it may not have fsynced) to the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable; skipped silently where the platform cannot."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:  # e.g. Windows cannot open a folder
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in _NO_FOLDER_FSYNC:
            raise
    finally:
        os.close(fd)


MAX_USER_FILE_BYTES = 200 * 10**6
"""The most a user's text file may hold: a CSV of a whole field's detected heads (a million heads at
about 60 bytes a line) fits with room; anything larger is not a scenario or a detection list."""


PIPE_WAIT_S = 5.0
"""How long a named pipe given as a file may wait for a writer to appear before it is refused (s)."""


def _open_to_read(path: Path, error: type[ValueError]) -> tuple[BinaryIO, bytes]:
    """``path`` open for reading without hanging on a named pipe nobody writes to (``open()`` would
    block for ever), and the bytes already read from it. A pipe with a writer (a shell's
    ``<(command)``, however slow the command) is read as any file; one without a writer waits
    PIPE_WAIT_S for one to appear, then is refused. A writer that stalls half-way is waited for.
    Where the platform has no non-blocking open (Windows) files open as usual."""
    if not hasattr(os, "O_NONBLOCK") or not hasattr(select, "poll"):
        return path.open("rb"), b""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        head = b""
        if stat.S_ISFIFO(os.fstat(fd).st_mode):
            try:
                head = os.read(fd, 65536)
                writer = bool(head)  # b"": no writer has opened it yet (or one closed it empty)
            except BlockingIOError:
                writer = True  # a writer holds it open and has not written yet
            if not writer:
                waiting = select.poll()
                waiting.register(fd, select.POLLIN)
                if not waiting.poll(PIPE_WAIT_S * 1000):
                    raise error(f"{path}: a pipe nobody writes to (waited {PIPE_WAIT_S:g} s for a writer)")
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.set_blocking(fd, True)  # devices and pipes: read the rest as a blocking stream
        return os.fdopen(fd, "rb"), head
    except BaseException:
        os.close(fd)
        raise


def read_user_text(path: Path, kind: str, missing: str = "file", error: type[ValueError] = ValueError) -> str:
    """A file the user named (a scenario, a CSV of heads) as UTF-8 text; every failure is an ``error``
    with one line naming the file: ``{path}: {missing} not found``, ``is a directory, not a {kind}``,
    ``cannot read (...)``, ``not UTF-8 text (byte N)``, ``larger than ... MB``: at most
    MAX_USER_FILE_BYTES are read, so a device or an endless pipe (``/dev/zero``) is not read for ever."""
    try:
        stream, head = _open_to_read(path, error)
        with stream:
            raw = head + stream.read(MAX_USER_FILE_BYTES + 1 - len(head))
        if len(raw) > MAX_USER_FILE_BYTES:
            raise error(f"{path}: larger than {MAX_USER_FILE_BYTES // 10**6} MB, too large for a {kind}")
        # As text mode reads it: universal newlines (a CSV written on Windows, or by csv's \r\n).
        return raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except FileNotFoundError:
        raise error(f"{path}: {missing} not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {kind}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start})") from None
