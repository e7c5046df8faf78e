"""Quick-look pictures of disc packings: true radii, periodic cell, colour by a quantity.

``render(atoms, color="spin")`` draws one frame on a matplotlib axis;
``save_png(frames, "out.png", frame=-1)`` and ``save_animation(frames, "out.gif")`` write
files (GIF through pillow, MP4 through ffmpeg when it is installed).

Colour quantities (:data:`QUANTITIES`): ``spin`` (angular velocity), ``dangle``
(angle change since the previous frame divided by the time between them, the emergent
spin of the SM; a frame without a predecessor falls back to ``spin`` and its colour bar
says so), ``angle``, ``force`` (|F|), ``speed`` (|v|), ``radius``, ``psi6`` (|psi6| over
Voronoi neighbours, :func:`chiralgran.analysis.psi6`), ``coordination`` (number of
Voronoi neighbours); or the name of any per-disc array in ``atoms.arrays`` (e.g. a
vorticity interpolated at the discs; diverging colours when it takes both signs).
"""
from __future__ import annotations

import os

import numpy as np

__all__ = [
    "QUANTITIES",
    "load_frames",
    "open_frames",
    "quantity",
    "render",
    "save_animation",
    "save_png",
]

QUANTITIES = {
    "spin": "angular velocity",
    "dangle": "angle change / time between frames",
    "angle": "angle (rad)",
    "force": "|force|",
    "speed": "|velocity|",
    "radius": "radius",
    "psi6": "|psi6|",
    "coordination": "Voronoi neighbours",
}
_DIVERGING = {"spin", "dangle", "angle"}


def _diverging(color, vals):
    """Diverging colours for signed quantities (and custom arrays of both signs)."""
    if color in QUANTITIES:
        return color in _DIVERGING
    return len(vals) > 0 and float(np.min(vals)) < 0.0 < float(np.max(vals))


def quantity(atoms, name, prev=None):
    """Per-particle values of ``name`` (see :data:`QUANTITIES`, or a per-disc array of
    ``atoms.arrays``) for ``atoms``."""
    custom = atoms.arrays.get(name) if name not in QUANTITIES else None
    if custom is not None and np.shape(custom) == (len(atoms),):
        return np.asarray(custom, float)
    if name not in QUANTITIES:
        import difflib
        near = difflib.get_close_matches(str(name), QUANTITIES, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown colour quantity {name!r}{hint}; choose one of "
                         f"{', '.join(QUANTITIES)}")
    n = len(atoms)
    if name == "spin":
        return np.asarray(atoms.arrays.get("angular_velocities", np.zeros(n)), float)
    if name == "dangle":
        if prev is None:
            return quantity(atoms, "spin")
        dt = float(atoms.info.get("time", 1.0)) - float(prev.info.get("time", 0.0))
        dth = atoms.arrays["angles"] - prev.arrays["angles"]
        return dth / dt if dt > 0 else dth
    if name == "angle":
        return np.asarray(atoms.arrays.get("angles", np.zeros(n)), float)
    if name == "force":
        res = getattr(atoms.calc, "results", {}) if atoms.calc is not None else {}
        f = res.get("forces")
        return np.zeros(n) if f is None else np.linalg.norm(np.asarray(f)[:, :2], axis=1)
    if name == "speed":
        return np.linalg.norm(atoms.get_velocities()[:, :2], axis=1)
    if name == "psi6":
        from .analysis import psi6
        return np.abs(psi6(atoms))
    if name == "coordination":
        from .analysis import coordination
        return coordination(atoms).astype(float)
    return np.asarray(atoms.arrays["radii"], float)


def _periodic_copies(atoms):
    """Centres (wrapped into the cell) plus images of discs that cross the boundary."""
    from .cell import Cell
    cell = Cell.from_atoms(atoms)
    r = np.asarray(atoms.arrays["radii"], float)
    frac = cell.fractional(cell.wrap(atoms.positions[:, :2]))
    # reach of a radius in fractional units along each axis
    reach = r[:, None] / cell.widths[None, :]
    idx, centres = [np.arange(len(r))], [cell.cartesian(frac)]
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            if (sx, sy) == (0, 0) or (sx and not cell.pbc[0]) or (sy and not cell.pbc[1]):
                continue
            f2 = frac + np.array([sx, sy], float)
            near = np.all((f2 > -reach) & (f2 < 1 + reach), axis=1)
            if near.any():
                idx.append(np.flatnonzero(near))
                centres.append(cell.cartesian(f2[near]))
    idx = np.concatenate(idx)
    return np.concatenate(centres), r[idx], idx


def render(atoms, color="spin", prev=None, ax=None, cmap=None, vmin=None, vmax=None,
           colorbar=True, title=None, images=True):
    """Draw ``atoms`` as discs of their true radii on ``ax``; returns (ax, collection).

    Periodic images of discs that cross a periodic boundary are drawn too and clipped to
    the cell outline.  ``prev`` (the previous frame) is needed for ``color="dangle"``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    vals = quantity(atoms, color, prev)
    if images:
        centres, radii, idx = _periodic_copies(atoms)
    else:
        centres, radii, idx = atoms.positions[:, :2], atoms.arrays["radii"], np.arange(len(atoms))
    div = _diverging(color, vals)
    if div and vmin is None and vmax is None:
        m = float(np.max(np.abs(vals))) if len(vals) else 1.0
        m = m if m > 0 else 1.0
        vmin, vmax = -m, m
    cmap = cmap or ("coolwarm" if div else "viridis")
    coll = PatchCollection([Circle(c, rr) for c, rr in zip(centres, radii)], cmap=cmap,
                           edgecolor="k", linewidth=0.3)
    coll.set_array(vals[idx])
    coll.set_clim(vmin, vmax)
    ax.add_collection(coll)
    H = atoms.cell.array[:2, :2]
    corners = np.array([[0, 0], H[0], H[0] + H[1], H[1]])
    outline = Polygon(corners, closed=True, fill=False, edgecolor="0.3", linewidth=1.0)
    ax.add_patch(outline)
    if images:
        coll.set_clip_path(outline)
    lo = np.minimum(corners.min(0), (centres - radii[:, None]).min(0))
    hi = np.maximum(corners.max(0), (centres + radii[:, None]).max(0))
    if images:
        lo, hi = corners.min(0), corners.max(0)
    pad = 0.02 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if title is None:
        t = atoms.info.get("time")
        title = f"step {atoms.info.get('step', '?')}" + (f", t = {t:.4g}" if t is not None else "")
        if color == "dangle" and prev is None:
            title += " (colour: spin; no previous frame)"
    ax.set_title(title)
    if colorbar:
        ax.figure.colorbar(coll, ax=ax, label=_colour_label(color, prev), shrink=0.8)
    return ax, coll


def _ase_frames(path):
    from ase.io import read
    from ase.io.formats import UnknownFileTypeError
    try:
        return read(path, ":")
    except (UnknownFileTypeError, StopIteration, UnicodeDecodeError, ValueError,
            KeyError, IndexError) as exc:
        raise ValueError(f"{path} is not a file chiralgran can draw ({type(exc).__name__}: "
                         f"{exc}); give an H5MD trajectory (.h5), a GSD file (.gsd), an "
                         "extended XYZ file or a checkpoint (.ckpt)") from None


def _is_checkpoint(path):
    try:
        with open(path, "rb") as fh:
            return fh.read(2) == b"PK"
    except OSError:
        return False


def open_frames(path):
    """The frames of a file as a sequence (``len``, ``[k]``), in a context manager.

    H5MD trajectories and GSD files are read lazily, one frame per ``[k]``, so drawing
    one frame of a long run reads that frame only; a checkpoint is one frame; other files
    are read by ASE (extxyz, ...).
    """
    import contextlib

    from .h5md import H5MDReader, is_h5md
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path} does not exist")
    if is_h5md(path):
        return H5MDReader(path)
    from .gsd import GSDReader, is_gsd
    if is_gsd(path):
        return GSDReader(path)
    if _is_checkpoint(path):
        from .checkpoint import load_dynamics
        dyn = load_dynamics(path)
        dyn.atoms.info.update(step=dyn.nsteps, time=dyn.get_time())
        return contextlib.nullcontext([dyn.atoms])
    return contextlib.nullcontext(_ase_frames(path))


def load_frames(path, index=slice(None)):
    """Frames from an H5MD trajectory, a GSD file, an extxyz/other ASE file, or a
    checkpoint: one ``Atoms`` for an int ``index``, a list for a slice (default all)."""
    from .frames import select
    with open_frames(path) as frames:
        return select(frames, index, path)


def _colour_label(color, prev):
    if color == "dangle" and prev is None:
        return "angular velocity (first frame: no previous frame for the angle change)"
    return QUANTITIES.get(color, color)


def save_png(frames, out, frame=-1, color="spin", dpi=150, **kw):
    """Render ``frames[frame]`` (with its predecessor for ``dangle``) to ``out``.

    ``frames`` is any sequence (a list, an :class:`~chiralgran.h5md.H5MDReader`): only the
    frame drawn and, for ``dangle``, the one before it are read.
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    n = len(frames)
    if not -n <= int(frame) < n:
        raise IndexError(f"frame {frame} out of range: there are {n} frames")
    k = range(n)[frame]
    prev = frames[k - 1] if (k > 0 and color == "dangle") else None
    fig, ax = plt.subplots(figsize=(6, 6))
    render(frames[k], color=color, prev=prev, ax=ax, **kw)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def _ffmpeg_rc():
    """matplotlib settings under which it finds ffmpeg: none if it finds one already
    (``animation.ffmpeg_path``, default the PATH), else the binary that the optional
    ``imageio-ffmpeg`` package ships (``pip install "chiralgran[video]"``); None if there
    is neither."""
    from matplotlib import animation
    if animation.writers.is_available("ffmpeg"):
        return {}
    try:
        import imageio_ffmpeg
        return {"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}
    except (ImportError, RuntimeError):
        return None


def _animation_writer(out, fps):
    """(matplotlib writer, rc settings) for ``out``; refuses what cannot be written."""
    from matplotlib import animation
    low = os.fspath(out).lower()
    if low.endswith(".mp4"):
        rc = _ffmpeg_rc()                      # applied to this call only
        if rc is None:
            raise RuntimeError("writing MP4 needs ffmpeg: pip install 'chiralgran[video]' "
                               "(imageio-ffmpeg), or put ffmpeg on the PATH (apt install "
                               "ffmpeg); or write a .gif instead")
        return animation.FFMpegWriter(fps=fps), rc
    if low.endswith(".gif"):
        return animation.PillowWriter(fps=fps), {}
    raise ValueError(f"animation file must end in .gif or .mp4, got {os.fspath(out)!r}")


def save_animation(frames, out, color="spin", fps=10, dpi=100, before=None, progress=False,
                   **kw):
    """Animate ``frames`` to ``out``: ``.gif`` (pillow) or ``.mp4`` (ffmpeg).

    ``before``: the frame preceding ``frames[0]`` (for ``dangle`` of the first frame);
    ``progress``: show a tqdm bar of the frames encoded.
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib import animation
    frames = list(frames)
    if not frames:
        raise ValueError("no frames to animate")
    out = os.fspath(out)
    writer, rc = _animation_writer(out, fps)
    prevs = [before] + frames[:-1]
    # fixed colour limits over the whole animation
    vals = np.concatenate([quantity(f, color, p) for f, p in zip(frames, prevs)])
    div = _diverging(color, vals)
    if div:
        m = float(np.max(np.abs(vals))) or 1.0
        kw.setdefault("vmin", -m)
        kw.setdefault("vmax", m)
    else:
        kw.setdefault("vmin", float(vals.min()))
        kw.setdefault("vmax", float(vals.max()) if vals.max() > vals.min()
                      else float(vals.min()) + 1)
    fig, ax = plt.subplots(figsize=(6, 6))
    cmap = kw.pop("cmap", None) or ("coolwarm" if div else "viridis")
    sm = plt.cm.ScalarMappable(norm=matplotlib.colors.Normalize(kw["vmin"], kw["vmax"]),
                               cmap=cmap)
    # the frames without a predecessor say so in their title (render)
    fig.colorbar(sm, ax=ax, label=_colour_label(color, prevs[-1]), shrink=0.8)

    def draw(i):
        ax.clear()
        render(frames[i], color=color, prev=prevs[i], ax=ax, colorbar=False, cmap=cmap, **kw)
        return ax.collections

    from tqdm import tqdm
    bar = tqdm(total=len(frames), unit="frame", desc=os.path.basename(out),
               disable=not progress, dynamic_ncols=True)

    def tick(i, n):
        bar.update(i + 1 - bar.n)

    anim = animation.FuncAnimation(fig, draw, frames=len(frames), blit=False)
    try:
        with matplotlib.rc_context(rc):
            anim.save(out, writer=writer, dpi=dpi, progress_callback=tick)
    finally:
        bar.close()
        plt.close(fig)
    return out
