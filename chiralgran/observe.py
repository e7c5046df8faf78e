"""Time-averaged observables accumulated inside the compiled step loop (the *compute*
layer, as LAMMPS computes/fixes ave/time).

Each :class:`StressAverage` owns an accumulator slot of the engine: while it is started,
every step adds the Irving-Kirkwood stress of that step, divided by that step's cell area,
to the slot.  Slots are independent, so any number of averages (different windows,
different regions) coexist on one dynamics; the engine computes the stress only while at
least one slot is active, so scenes that do not look at it do not pay for it.
Sub-regions: each contact gives half of its f_ij r_ij to the region of each of its two
discs (docs/model.md, "Observables").
"""
from __future__ import annotations

import numpy as np

from .cell import Cell
from .strain import stress_components

__all__ = ["StressAverage", "slab_regions"]


def slab_regions(atoms, nslabs: int, axis: int = 1) -> np.ndarray:
    """Region index (N,) of each disc in ``nslabs`` equal slabs along ``axis`` (0: x, 1: y)
    of the cell, measured in fractional coordinates (so slabs follow a sheared cell)."""
    if nslabs < 1:
        raise ValueError(f"nslabs must be >= 1, got {nslabs!r}")
    f = Cell.from_atoms(atoms).fractional(atoms.positions[:, :2])[:, axis]
    f = f - np.floor(f)
    return np.minimum((f * nslabs).astype(np.int32), nslabs - 1)


class StressAverage:
    """Time average of the IK stress of the cell and of sub-regions over a run.

    Parameters
    ----------
    dyn : DrivenDynamics
        The dynamics whose steps are averaged.
    regions : array_like of int, shape (N,), optional
        Region of each disc (-1: none), e.g. :func:`slab_regions`.

    Notes
    -----
    ``mean`` is (1/T) integral of sigma(t) dt with sigma(t) = -(1/A(t)) sum f_ij r_ij, the
    area taken at every step.  A region's stress is normalised by the cell area times the
    region's share of the discs.

    Examples
    --------
    >>> avg = StressAverage(dyn, regions=slab_regions(atoms, 10))
    >>> avg.start(); dyn.run(10_000); avg.compute()     # doctest: +SKIP
    >>> avg.mean, avg.region_mean, avg.components        # doctest: +SKIP
    """

    def __init__(self, dyn, regions=None):
        self.dyn = dyn
        n = len(dyn.atoms)
        if regions is not None:
            reg = np.asarray(regions, dtype=np.int32)
            if reg.shape != (n,):
                raise ValueError(f"regions must have shape ({n},), got {reg.shape}")
            self.nregion = int(reg.max()) + 1 if reg.size and reg.max() >= 0 else 0
            self.regions = reg
            self._counts = np.bincount(reg[reg >= 0], minlength=self.nregion)
        else:
            self.regions, self.nregion, self._counts = None, 0, None
        self._slot = None
        self._engine = None
        self._mean = self._region_mean = None
        self.time = 0.0

    def _open(self):
        eng = self.dyn._engine_checked()
        if self._slot is None or self._engine is not eng:
            self._engine = eng
            self._slot = eng.slot_open(self.regions if self.nregion else None)
        return eng

    def start(self):
        """Reset the accumulators and start accumulating; returns self."""
        eng = self._open()
        eng.slot_reset(self._slot)
        eng.slot_activate(self._slot, True)
        return self

    def compute(self, stop: bool = True):
        """Average over the steps run since :meth:`start` (and, with ``stop``, stop
        accumulating); returns self."""
        if self._slot is None:
            raise RuntimeError("no steps accumulated: call start(), then run the dynamics")
        eng = self._engine
        time, acc, reg, acc_raw, reg_raw, (amin, amax) = eng.slot_read(self._slot)
        if time <= 0:
            raise RuntimeError("no steps accumulated: call start(), then run the dynamics")
        self.time = time
        # a constant area (simple shear, walls, no strain step in the window): divide once
        # at the end; otherwise the per-step division
        const = amax - amin <= 1e-14 * amax
        area = Cell(eng.cell()[0]).area                 # = the constant area, as numpy has it
        self._mean = -(acc_raw / time) / area if const else -acc / time
        if self.nregion:
            n = eng.n
            share = np.where(self._counts > 0, self._counts / n, np.nan)
            rr = -(reg_raw[: self.nregion] / time) / area if const else \
                -reg[: self.nregion] / time
            self._region_mean = rr / share[:, None, None]
        if stop:
            eng.slot_activate(self._slot, False)
        return self

    def restart(self):
        """:meth:`compute` the window so far, then start a new one (no step is lost or
        counted twice); returns self."""
        self.compute(stop=False)
        self._engine.slot_reset(self._slot)
        return self

    def close(self):
        """Release the engine slot (also done when the object is garbage-collected)."""
        if self._slot is not None and self._engine is not None:
            try:
                self._engine.slot_close(self._slot)
            except ValueError:
                pass
        self._slot = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass

    def _need(self):
        if self._mean is None:
            raise RuntimeError("call compute() first")

    @property
    def mean(self) -> np.ndarray:
        """Time-averaged full stress (2, 2), sigma[a, b], per unit area."""
        self._need()
        return self._mean.copy()

    @property
    def region_mean(self):
        """Time-averaged stress of each region (nregion, 2, 2), per unit region area (the
        cell area times the region's fraction of the discs), or None without regions."""
        self._need()
        return None if self._region_mean is None else self._region_mean.copy()

    @property
    def components(self) -> np.ndarray:
        """(s0, s1, s2, s3) of :attr:`mean` (chiralgran.strain)."""
        return stress_components(self.mean)

    @property
    def region_components(self):
        """(nregion, 4) components of :attr:`region_mean`, or None without regions."""
        rm = self.region_mean
        return None if rm is None else stress_components(rm)
