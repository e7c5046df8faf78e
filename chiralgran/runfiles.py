"""The files of a run: atomic replacement, one writer per run, stale temporaries, and the
overwrite policy shared by every command.

* :func:`atomic_output` writes a file under a temporary name in the same folder and moves
  it into place (``os.replace``) only when it is complete: a reader never sees a partial
  file and a failed write leaves the previous file untouched.
* :class:`RunLock` holds an OS lock (``fcntl.flock``) on ``.<name>.lock`` next to each
  output of a run; a second writer is refused with the holder's pid.  The kernel drops the
  lock when the holder exits, also on SIGKILL.
* :func:`remove_stale_temporaries` deletes what a killed writer of *this* output left
  (``.<name>.*.tmp*``, ``<name>.recover.tmp``); call it while holding the lock.
* :func:`check_outputs` is the overwrite policy: an existing output is refused unless the
  user passed ``--overwrite``; two outputs on one path and outputs that are folders are
  always refused.  Commands call it before writing anything.
"""
from __future__ import annotations

import contextlib
import glob
import os
import tempfile

__all__ = [
    "RunLock",
    "RunLockedError",
    "atomic_output",
    "check_outputs",
    "fsync_dir",
    "remove_stale_temporaries",
]


class RunLockedError(ValueError):
    """Another process is writing the same run."""


def fsync_dir(folder):
    """fsync a folder (so that a rename in it is durable); errors are ignored."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _file_mode(path):
    """Permissions for the new file: those of the file it replaces, else 0o666 & ~umask."""
    try:
        return os.stat(path).st_mode & 0o777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def temporary_name(path):
    """A fresh temporary file next to ``path`` (``.<name>.<random>.tmp<ext>``, the
    extension kept for writers that infer the format from it); returns ``(fd, tmp)``."""
    path = os.path.abspath(os.fspath(path))
    folder, name = os.path.split(path)
    ext = os.path.splitext(name)[1]
    return tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp" + ext)


@contextlib.contextmanager
def atomic_output(path):
    """Context manager yielding a temporary path to write ``path`` to.

    On a normal exit the temporary file is fsynced and renamed over ``path``; on an
    exception (or KeyboardInterrupt) it is deleted and ``path`` is left as it was.
    """
    path = os.path.abspath(os.fspath(path))
    fd, tmp = temporary_name(path)
    os.close(fd)
    try:
        os.chmod(tmp, _file_mode(path))
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(os.path.dirname(path))


def remove_stale_temporaries(path):
    """Delete the temporary files a killed writer of ``path`` left behind; returns them."""
    path = os.path.abspath(os.fspath(path))
    folder, name = os.path.split(path)
    pat = glob.escape(os.path.join(folder, "." + name + "."))
    found = set(glob.glob(pat + "*.tmp") + glob.glob(pat + "*.tmp" + os.path.splitext(name)[1]))
    found.update(glob.glob(glob.escape(path) + ".recover.tmp"))
    removed = []
    for p in sorted(found):
        with contextlib.suppress(OSError):
            os.unlink(p)
            removed.append(p)
    return removed


def _lock_path(path):
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    return os.path.join(folder, f".{name}.lock")


class RunLock:
    """Exclusive OS locks on the outputs of one run (``fcntl.flock`` on ``.<name>.lock``).

    Parameters
    ----------
    paths : iterable of str
        The files the run writes.

    Raises
    ------
    RunLockedError
        When another process holds one of them; the message names the file and the pid.

    The lock files stay in the folder (deleting them would let two writers lock different
    files of the same name); only the lock, which dies with its process, counts.
    """

    def __init__(self, paths):
        import fcntl
        self._fds = []
        try:
            for p in sorted({os.path.abspath(os.fspath(p)) for p in paths}):
                lp = _lock_path(p)
                fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o644)
                self._fds.append(fd)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                    raise RunLockedError(
                        f"{p} is being written by process {holder} (a chiralgran run or "
                        f"resume of the same run); wait for it to finish or stop it "
                        f"(kill {holder}), then retry") from None
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except BaseException:
            self.release()
            raise

    def release(self):
        """Drop the locks (also done by the kernel when the process ends)."""
        for fd in self._fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def check_outputs(outputs, overwrite, flag="--overwrite"):
    """The overwrite policy: validate the outputs of a command before it writes.

    Parameters
    ----------
    outputs : dict label -> path or None
        What the command will write, labelled for the message (e.g. a scene key
        ``"scene.output.h5md"`` or ``"-o"``); None entries are skipped.
    overwrite : bool
        The user asked to replace existing files.
    flag : str
        The option that allows it, named in the message.

    Raises
    ------
    FileExistsError
        An output exists and ``overwrite`` is false.
    ValueError
        Two outputs share a path, or an output is an existing folder.
    """
    seen = {}
    for label, p in outputs.items():
        if not p:
            continue
        ap = os.path.abspath(os.fspath(p))
        if ap in seen:
            raise ValueError(f"{label} and {seen[ap]} are the same file {p}: give each "
                             "output its own name")
        seen[ap] = label
        if os.path.isdir(ap):
            raise ValueError(f"{label} = {p} is a folder, not a file name")
        if os.path.exists(ap) and not overwrite:
            raise FileExistsError(f"{p} exists ({label}); pass {flag} to replace it")
