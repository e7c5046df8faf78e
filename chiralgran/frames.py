"""Indexing shared by the files of frames (H5MD, GSD, and what ``chiralgran view`` reads):
an int gives one frame (negative counts from the end), a slice a list, and a frame out of
range an ``IndexError`` naming the file and its number of frames."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["FrameFile", "select"]


def select(frames: Sequence, index: int | slice, path: str,
           get: Callable[[int], Any] | None = None):
    """Frame ``index`` of ``frames`` (``len(frames)`` of them, read by ``get(k)`` with
    ``0 <= k < len``, default ``frames[k]``): int -> one frame, slice -> list."""
    get = frames.__getitem__ if get is None else get
    n = len(frames)
    if isinstance(index, slice):
        return [get(k) for k in range(n)[index]]
    k = int(index)
    if not -n <= k < n:
        raise IndexError(f"frame {index} out of range: {path} has {n} frames")
    return get(k % n)


class FrameFile:
    """A file of frames read lazily, one per ``[k]``, and a context manager.

    Subclasses set ``path`` and give ``__len__``, ``_frame(k)`` (``0 <= k < len``) and
    ``close()``.
    """

    path: str

    def __getitem__(self, index):
        return select(self, index, self.path, self._frame)

    def close(self):
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
