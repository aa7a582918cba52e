"""Output directories that cannot be abused: every write stays inside the directory.

An :class:`OutputDir` is the only way flexslew writes a run's, a report's or a campaign's files.
It refuses names that leave the directory (``..``, absolute paths, separators in a leaf name),
never follows a symlink found inside it (reads and writes open with ``O_NOFOLLOW``; a symlink in
the way is refused, not followed), writes atomically (a private temporary file in the same
directory, then ``os.replace``, which replaces a directory entry and never writes through a
link), and turns every operating-system failure (read-only, missing, disk full, ``/proc``) into
an :class:`~flexslew.errors.OutputError` that names the path and the fix.

``lock()`` takes an exclusive ``flock`` on ``DIR/.lock`` for the life of a job: a second job on
the same directory gets an error naming the holder (pid, host, start time).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import time
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError

__all__ = ["OutputDir", "os_error"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def os_error(exc: OSError, path, what: str) -> OutputError:
    """An :class:`OutputError` for ``exc`` raised while doing ``what`` to ``path``."""
    code = exc.errno
    if code == errno.ENOSPC or code == errno.EDQUOT:
        fix = "the disk is full; free space or choose another --out"
    elif code in (errno.EACCES, errno.EPERM, errno.EROFS):
        fix = "it is not writable; choose a directory you can write to"
    elif code == errno.ENOENT:
        fix = "a parent directory does not exist; create it or choose another path"
    elif code == errno.ENOTDIR:
        fix = "a part of the path is a file, not a directory; choose another path"
    elif code == errno.ELOOP:
        fix = "it is a symbolic link, which flexslew does not follow inside an output directory"
    else:
        fix = "choose another path"
    return OutputError(f"{what} {path}: {exc.strerror or exc}; {fix}")


def _check_leaf(name: str) -> str:
    if (not isinstance(name, str) or not name or name in (".", "..") or "/" in name
            or "\\" in name or "\0" in name):
        raise OutputError(f"file name {name!r}: must be a plain file name inside the output "
                          f"directory (no '/', '..' or empty name)")
    return name


class OutputDir:
    """A directory flexslew writes into, with every write kept inside it.

    Parameters
    ----------
    path : str or Path
        The directory. Created (with its parents) unless ``create`` is False. A path that is an
        existing file, or a symlink, is refused.
    create : bool, default True
        Create the directory when missing; False requires it to exist (for reading back).
    what : str, default "--out"
        How the user named this directory, for messages.
    """

    def __init__(self, path, *, create: bool = True, what: str = "--out"):
        self.what = what
        if not str(path).strip():
            # Path("") is "." : an empty --out would write into the working directory
            raise OutputError(f"{what} = {str(path)!r}: empty; give a directory name (\".\" "
                              f"for the working directory)")
        p = Path(os.path.expanduser(str(path)))
        self.path = p
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise os_error(exc, p, f"{what}: cannot inspect") from None
        if st is not None and stat.S_ISLNK(st.st_mode):
            raise OutputError(f"{what} = {p}: is a symbolic link; flexslew does not write "
                              f"through links; pass the real directory")
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{what} = {p}: exists and is not a directory; choose a "
                              f"directory path")
        if st is None:
            if not create:
                raise OutputError(f"{what} = {p}: no such directory")
            try:
                p.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise os_error(exc, p, f"{what}: cannot create") from None
        try:
            self._fd = os.open(p, os.O_RDONLY | _DIRECTORY | _NOFOLLOW | _CLOEXEC)
        except OSError as exc:
            raise os_error(exc, p, f"{what}: cannot open") from None
        self._lock_fd = None

    # -- paths ---------------------------------------------------------------------------------
    def __truediv__(self, name: str) -> Path:
        return self.path / _check_leaf(name)

    def _entry(self, name: str):
        """``lstat`` of entry ``name`` (None if absent), never following a link."""
        try:
            return os.stat(_check_leaf(name), dir_fd=self._fd, follow_symlinks=False)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise os_error(exc, self.path / name, "cannot inspect") from None

    def exists(self, name: str) -> bool:
        st = self._entry(name)
        return st is not None and stat.S_ISREG(st.st_mode)

    def names(self) -> list[str]:
        """Names of the regular files directly inside (symlinks and others left out)."""
        out = []
        for n in os.listdir(self._fd):
            st = self._entry(n)
            if st is not None and stat.S_ISREG(st.st_mode):
                out.append(n)
        return sorted(out)

    def subdir(self, name: str, *, create: bool = True) -> "OutputDir":
        """A sub-directory ``name`` (created if missing); a symlink or file there is refused."""
        st = self._entry(name)
        if st is not None and not stat.S_ISDIR(st.st_mode):
            kind = "a symbolic link" if stat.S_ISLNK(st.st_mode) else "not a directory"
            raise OutputError(f"{self.path / name}: is {kind}; flexslew writes only into real "
                              f"directories inside {self.what}; remove it or choose another "
                              f"{self.what}")
        if st is None:
            if not create:
                raise OutputError(f"{self.path / name}: no such directory")
            try:
                os.mkdir(name, dir_fd=self._fd)
            except FileExistsError:
                pass
            except OSError as exc:
                raise os_error(exc, self.path / name, "cannot create") from None
        return OutputDir(self.path / name, create=False, what=self.what)

    # -- reading -------------------------------------------------------------------------------
    def read_bytes(self, name: str) -> bytes:
        """The bytes of regular file ``name``; a symlink is refused (``O_NOFOLLOW``)."""
        try:
            fd = os.open(_check_leaf(name), os.O_RDONLY | _NOFOLLOW | _CLOEXEC, dir_fd=self._fd)
        except OSError as exc:
            raise os_error(exc, self.path / name, "cannot read") from None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise OutputError(f"{self.path / name}: is not a regular file")
            chunks = []
            while True:
                b = os.read(fd, 1 << 20)
                if not b:
                    break
                chunks.append(b)
            return b"".join(chunks)
        finally:
            os.close(fd)

    def read_text(self, name: str) -> str:
        try:
            return self.read_bytes(name).decode("utf-8")
        except UnicodeDecodeError:
            raise OutputError(f"{self.path / name}: is not UTF-8 text") from None

    # -- writing -------------------------------------------------------------------------------
    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write ``data`` to ``name`` atomically; an existing symlink there is replaced, never
        followed. Returns the path written."""
        _check_leaf(name)
        st = self._entry(name)
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{self.path / name}: is a directory; remove it or choose another "
                              f"{self.what}")
        tmp = f".{name}.{os.getpid()}.{time.monotonic_ns()}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC,
                         0o644, dir_fd=self._fd)
        except OSError as exc:
            raise os_error(exc, self.path / name, "cannot write") from None
        try:
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view):]
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, name, src_dir_fd=self._fd, dst_dir_fd=self._fd)
        except OSError as exc:
            try:
                os.unlink(tmp, dir_fd=self._fd)
            except OSError:
                pass
            raise os_error(exc, self.path / name, "cannot write") from None
        return self.path / name

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode("utf-8"))

    def write_figure(self, name: str, fig, **savefig_kw) -> Path:
        """Render a Matplotlib figure in memory (format from the name) and write it here."""
        import io
        buf = io.BytesIO()
        fmt = savefig_kw.pop("format", None) or Path(name).suffix.lstrip(".") or "png"
        fig.savefig(buf, format=fmt, **savefig_kw)
        return self.write_bytes(name, buf.getvalue())

    def write_parquet(self, name: str, table) -> Path:
        """Write a pyarrow table as Parquet, in memory first, then atomically."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        return self.write_bytes(name, sink.getvalue().to_pybytes())

    def remove(self, name: str) -> None:
        """Remove entry ``name`` (a file or a link, never what a link points to)."""
        st = self._entry(name)
        if st is None:
            return
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{self.path / name}: is a directory; flexslew removes only files")
        try:
            os.unlink(name, dir_fd=self._fd)
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise os_error(exc, self.path / name, "cannot remove") from None

    # -- exclusive use -------------------------------------------------------------------------
    @contextmanager
    def lock(self, job: str = "flexslew"):
        """Hold an exclusive lock on this directory for the body of the ``with``.

        A second holder (another process, or this one) gets an :class:`OutputError` naming the
        holder recorded in ``.lock``. The lock is released when the process ends, however it
        ends, so a killed job never leaves a stale lock.
        """
        try:
            fd = os.open(".lock", os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o644,
                         dir_fd=self._fd)
        except OSError as exc:
            raise os_error(exc, self.path / ".lock", "cannot lock") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise OutputError(f"{self.what} = {self.path}: is in use by another flexslew job "
                              f"({holder}); wait for it to finish or choose another "
                              f"{self.what}") from None
        info = json.dumps({"job": job, "pid": os.getpid(), "host": socket.gethostname(),
                           "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        os.ftruncate(fd, 0)
        os.pwrite(fd, info.encode(), 0)
        try:
            yield self
        finally:
            try:
                os.ftruncate(fd, 0)
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)

    def close(self):
        if getattr(self, "_fd", None) is not None:
            os.close(self._fd)
            self._fd = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def __repr__(self):
        return f"OutputDir({str(self.path)!r})"
