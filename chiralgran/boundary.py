"""Boundary-driven slabs (paper Fig. 3f, SM "Driving from the boundary"): the scene, its
layers and slabs, and the spin profile across them.

The slab is a triangular lattice (bonds along x) periodic in x only; the bottom and the top
layer are the walls of :class:`chiralgran.BoundaryShear`.  Layers are the lattice rows,
numbered from the bottom; slabs group ``per_slab`` consecutive layers (the SM
coarse-grains over 10).  :func:`slab_index` is the region array of the per-slab stress
and elastic tensor (``ElasticTensor(drive=BoundaryShear(...), regions=...)``); pass the
wall mask to leave the walls out of every slab (docs/model.md, "Boundary-driven slabs").
"""
from __future__ import annotations

import numpy as np

from .build.lattice import lattice_spacing, triangular_lattice
from .calculator import ChiralGranular

__all__ = ["boundary_scene", "layer_index", "layer_profile", "slab_index"]


def boundary_scene(nx=10, layers=100, phi=0.92, eps=0.6, nthreads=None, **model):
    """Triangular lattice of ``nx`` discs per row and ``layers`` rows, periodic in x only,
    with a :class:`~chiralgran.ChiralGranular` calculator (the SM's 100-layer system).

    Parameters
    ----------
    nx : int
        Discs per layer (the SM does not give the width).
    layers : int
        Rows (even), the two walls included.
    phi, eps, nthreads, **model
        As in :func:`chiralgran.build.lattice_scene`.

    Returns
    -------
    ase.Atoms
        ``pbc = (True, False, False)``; the cell height is ``layers`` row spacings.
    """
    atoms = triangular_lattice(nx, layers, phi=phi)
    atoms.pbc = (True, False, False)
    atoms.calc = ChiralGranular(eps=eps, nthreads=nthreads, **model)
    return atoms


def layer_index(y, phi=0.92, radius=1.0):
    """Row (layer) of each disc from its y (N,), 0 at the bottom, for a triangular lattice
    of packing fraction ``phi`` (row spacing sqrt(3)/2 a).  Use the initial positions."""
    y = np.asarray(y, float)
    h = lattice_spacing(phi, radius) * np.sqrt(3) / 2
    lab = np.rint((y - y.min()) / h).astype(int)
    if np.abs((y - y.min()) / h - lab).max() > 0.25:
        raise ValueError("positions are not rows of a triangular lattice at this phi: pass "
                         "the initial positions and the lattice's phi")
    return lab


def slab_index(layers, per_slab=10, exclude=None):
    """Slab (layers // per_slab) of each disc from its :func:`layer_index`; the region
    array for a per-slab stress (``chiralgran.observe.StressAverage(regions=...)``) or
    tensor (``ElasticTensor(regions=...)``).

    Parameters
    ----------
    layers : array_like of int (N,)
        Layer of every disc.
    per_slab : int
        Layers per slab.
    exclude : array_like of bool (N,), optional
        Discs in no slab (region -1), e.g. ``BoundaryShear(...).wall_mask(atoms)``: a
        region's stress is normalised by its share of the discs, so leaving the walls out
        gives the edge slabs the area of the discs that have contacts on both sides.

    Returns
    -------
    ndarray of int32 (N,)
    """
    if per_slab < 1:
        raise ValueError(f"per_slab must be >= 1, got {per_slab!r}")
    out = (np.asarray(layers, int) // int(per_slab)).astype(np.int32)
    if exclude is not None:
        ex = np.asarray(exclude, bool)
        if ex.shape != out.shape:
            raise ValueError(f"exclude must have the shape of layers {out.shape}, got "
                             f"{ex.shape}")
        out[ex] = -1
    return out


def layer_profile(values, groups):
    """Mean of ``values`` (N,) per group (layer or slab) and the count, each (ngroups,)."""
    g = np.asarray(groups, int)
    n = g.max() + 1
    cnt = np.bincount(g, minlength=n)
    return np.bincount(g, np.asarray(values, float), minlength=n) / np.maximum(cnt, 1), cnt
