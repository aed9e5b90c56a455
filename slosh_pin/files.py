"""Writing output files safely: the one way slosh_pin puts a file on disk.

Every output is written to a fresh temporary file in the target's own folder (``tempfile.mkstemp``:
an unpredictable name opened with ``O_EXCL``, so a link planted in the folder is never followed),
flushed to disk (``fsync``) and then renamed over the final name (``os.replace``, atomic on POSIX:
a reader sees the old file or the new one, never half of one). Several files written in one
:class:`Batch` appear together or not at all.

The final name is checked first, without opening it (opening a FIFO for reading blocks forever,
opening a device can act on it): a symlink, a directory, a FIFO, a socket or a device is refused.
Any ``OSError`` on the way (full disk, read-only file system, missing folder, name too long,
permission denied, ``/proc``) becomes a one-line :class:`SloshModelError` naming the path and the
reason, and the temporary file is removed, so a failure leaves nothing behind.

:func:`is_ours` tells whether an existing regular file carries a marker that slosh_pin wrote (for
"refuse to overwrite a file we did not write"); it never opens anything but a regular file.
"""
from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

from .errors import SloshModelError

#: Bytes read from the head of an existing file when looking for our marker.
MARKER_WINDOW = 4096


def _reason(e: OSError) -> str:
    return e.strerror or os.strerror(e.errno or 0) or type(e).__name__


def fail(path, label: str, e: OSError) -> SloshModelError:
    """The one-line error for an ``OSError`` while writing ``path``."""
    return SloshModelError(f"{label}{' ' if label else ''}{path}: cannot write: {_reason(e)}")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "not a regular file"


def _lstat(path: Path, label: str):
    """``os.lstat`` of ``path``, or None when it does not exist."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        raise fail(path, label, e) from None


def check_target(path: str | os.PathLike, label: str = "") -> Path:
    """``path`` as a Path if it can be written: its folder exists and is writable, its name is not
    too long, and it is absent or a regular file (never a symlink, directory, FIFO, socket or
    device). Otherwise a one-line SloshModelError. Opens nothing."""
    p = Path(path)
    pre = f"{label}{' ' if label else ''}{p}"
    if not p.name or p.name in (".", ".."):
        raise SloshModelError(f"{pre}: not a file name")
    st = _lstat(p, label)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise SloshModelError(f"{pre}: is {_kind(st.st_mode)}; refusing to replace it")
    folder = p.parent
    try:
        is_dir = stat.S_ISDIR(os.stat(folder).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        is_dir = False
    except OSError as e:
        raise fail(p, label, e) from None
    if not is_dir:
        raise SloshModelError(f"{pre}: folder {folder} does not exist")
    try:
        name_max = os.pathconf(folder, "PC_NAME_MAX")
    except OSError:
        name_max = 255
    if len(os.fsencode(p.name)) > name_max:
        raise SloshModelError(f"{pre}: file name longer than {name_max} bytes")
    if not os.access(folder, os.W_OK):
        raise fail(p, label, OSError(errno.EACCES, "folder is not writable (permission denied "
                                     "or read-only file system)"))
    return p


def make_folder(path: str | os.PathLike, label: str = "") -> Path:
    """``path`` as an existing folder (created with its parents if missing); a one-line
    SloshModelError if it exists as something else or cannot be created."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise SloshModelError(f"{label}{' ' if label else ''}{p}: exists and is not a directory") from None
    except OSError as e:
        raise fail(p, label, e) from None
    return p


def _mode() -> int:
    """The permission bits a plain ``open(path, "w")`` would give (0o666 less the umask; mkstemp's
    own 0o600 would hide outputs from the user's group). Python can read the umask only by setting it."""
    mask = os.umask(0o22)
    os.umask(mask)
    return 0o666 & ~mask


class Batch:
    """Files written together: ``open`` gives a file object on a fresh temporary file beside each
    final name; leaving the ``with`` block normally syncs and renames them all into place, leaving
    it by an exception (or any failure while finishing) removes every temporary file and replaces
    nothing. OSErrors come out as one-line SloshModelErrors."""

    def __init__(self, label: str = ""):
        self.label = label
        self._staged: list[tuple[Path, str, object]] = []

    def open(self, path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8",
             newline: str | None = None):
        if mode not in ("w", "wb"):
            raise ValueError(f"Batch.open: mode {mode!r}, expected 'w' or 'wb'")
        p = check_target(path, self.label)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name[:40]}.", suffix=".tmp", dir=p.parent)
        except OSError as e:
            raise fail(p, self.label, e) from None
        try:
            f = os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": encoding, "newline": newline}))
        except Exception:
            os.close(fd)
            os.unlink(tmp)
            raise
        self._staged.append((p, tmp, f))
        return f

    def __enter__(self) -> "Batch":
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if kind is None:
            self.commit()
            return False
        name = self._staged[-1][0] if self._staged else ""
        self._discard()
        if isinstance(exc, OSError):
            raise fail(name, self.label, exc) from None
        return False

    def _discard(self) -> None:
        for _, tmp, f in self._staged:
            try:
                f.close()
            except OSError:
                pass
            try:
                os.unlink(tmp)
            except OSError:
                pass
        self._staged = []

    def commit(self) -> None:
        """Sync every staged file, then rename each over its final name (checked again just before,
        so nothing swapped in meanwhile is replaced)."""
        current = None
        try:
            mode = _mode()
            for current, _, f in self._staged:
                f.flush()
                os.fsync(f.fileno())
                os.fchmod(f.fileno(), mode)
                f.close()
            for current, tmp, _ in self._staged:
                check_target(current, self.label)
                os.replace(tmp, current)
        except OSError as e:
            self._discard()
            raise fail(current, self.label, e) from None
        except BaseException:
            self._discard()
            raise
        folders = {p.parent for p, _, _ in self._staged}
        self._staged = []
        _sync_folders(folders)


def _sync_folders(folders) -> None:
    """fsync each folder so the renames themselves reach the disk (best effort)."""
    for folder in folders:
        try:
            fd = os.open(folder, os.O_RDONLY)
        except OSError:
            continue
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)


def write_bytes(path: str | os.PathLike, data: bytes, label: str = "") -> Path:
    """Write ``data`` to ``path`` safely (see the module doc); returns the Path."""
    with Batch(label) as b:
        b.open(path, "wb").write(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, label: str = "", encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` safely (see the module doc); returns the Path."""
    with Batch(label) as b:
        b.open(path, "w", encoding=encoding).write(text)
    return Path(path)


def is_ours(path: str | os.PathLike, marker: bytes) -> bool:
    """True if ``path`` is a regular file whose first MARKER_WINDOW bytes contain ``marker``.
    A symlink, FIFO, device or anything else is never opened and is not ours."""
    st = _lstat(Path(path), "")
    if st is None or not stat.S_ISREG(st.st_mode):
        return False
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError:
        return False
    try:
        now = os.fstat(fd)
        if not stat.S_ISREG(now.st_mode) or (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
            return False
        return marker in os.read(fd, MARKER_WINDOW)
    except OSError:
        return False
    finally:
        os.close(fd)
