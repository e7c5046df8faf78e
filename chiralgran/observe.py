"""Time-averaged observables accumulated inside the compiled step loop.

The engine accumulates the Irving-Kirkwood stress only while an observer asks for it
(``want_stress`` / ``accumulate``), so scenes that do not look at the stress do not pay
for it.  Sub-regions: each contact gives half of its f_ij r_ij to the region of each of
its two discs (docs/model.md, "Observables").
"""
from __future__ import annotations

import numpy as np

from .cell import Cell
from .strain import stress_components

__all__ = ["StressAverage", "slab_regions"]


def slab_regions(atoms, nslabs, axis=1):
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

    Examples
    --------
    >>> avg = StressAverage(dyn, regions=slab_regions(atoms, 10))
    >>> avg.start(); dyn.run(10_000); avg.compute()     # doctest: +SKIP
    >>> avg.mean, avg.region_mean, avg.components        # doctest: +SKIP
    """

    def __init__(self, dyn, regions=None):
        self.dyn = dyn
        eng = dyn.engine
        if regions is not None:
            reg = np.asarray(regions, dtype=np.int32)
            if reg.shape != (eng.n,):
                raise ValueError(f"regions must have shape ({eng.n},), got {reg.shape}")
            self.nregion = int(reg.max()) + 1 if reg.size and reg.max() >= 0 else 0
            self.regions = reg
        else:
            self.regions, self.nregion = None, 0
        self._mean = self._region_mean = None
        self.time = 0.0

    def start(self):
        """Reset the accumulators and switch accumulation on; returns self."""
        eng = self.dyn.engine
        if self.regions is not None:
            eng.set_regions(self.regions, self.nregion)
        eng.want_stress = True
        eng.accumulate = True
        eng.reset_accumulators()
        return self

    def compute(self):
        """Average over the steps run since :meth:`start` and stop accumulating; returns
        self."""
        eng = self.dyn.engine
        if eng.acc_time <= 0:
            raise RuntimeError("no steps accumulated: call start(), then run the dynamics")
        area = Cell(eng.get_cell()[0]).area
        self.time = float(eng.acc_time)
        raw = np.asarray(eng.acc_stress) / self.time
        self._mean = -raw.reshape(2, 2) / area
        if self.nregion:
            counts = np.bincount(self.regions[self.regions >= 0], minlength=self.nregion)
            # region area: the cell area times the region's share of the discs
            reg_area = area * counts / eng.n
            rr = np.asarray(eng.acc_region)[: self.nregion] / self.time
            self._region_mean = -rr.reshape(-1, 2, 2) / reg_area[:, None, None]
        eng.accumulate = False
        eng.want_stress = False
        return self

    @property
    def mean(self):
        """Time-averaged full stress (2, 2), sigma[a, b], per unit area."""
        return self._mean

    @property
    def region_mean(self):
        """Time-averaged stress of each region (nregion, 2, 2), per unit region area (the
        cell area times the region's fraction of the discs)."""
        return self._region_mean

    @property
    def components(self):
        """(s0, s1, s2, s3) of :attr:`mean` (chiralgran.strain)."""
        return stress_components(self._mean)
