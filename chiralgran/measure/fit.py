"""The fit of the elastic tensor: pure functions of a stress-strain series.

Nothing here runs a simulation: :func:`fit_elastic_tensor` takes a
:class:`~chiralgran.measure.series.StressStrainSeries` (measured, loaded from a file, or
synthetic) and returns an :class:`ElasticFit`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MODULI", "block_average", "fit_slope", "named_moduli", "named_moduli_err",
           "ElasticFit", "fit_elastic_tensor", "fit_columns"]

#: named moduli: name -> how it is read from C (SM Eq. constitutive_full)
MODULI = ("B", "Lambda", "A", "Gamma", "G1", "G2", "Ke", "Ko")


def block_average(x, nblocks: int = 5):
    """Mean of ``x`` along axis 0 and its standard error from ``nblocks`` contiguous blocks
    (the trailing remainder is dropped for the error).  With fewer than 2 blocks the
    error is NaN."""
    x = np.asarray(x, float)
    mean = x.mean(axis=0)
    nb = int(min(nblocks, len(x)))
    if nb < 2:
        return mean, np.full_like(mean, np.nan)
    m = len(x) // nb
    blocks = x[: nb * m].reshape(nb, m, *x.shape[1:]).mean(axis=1)
    return mean, blocks.std(axis=0, ddof=1) / np.sqrt(nb)


def fit_slope(x, y, yerr=None):
    """Least-squares slope of y against x (free intercept).

    Returns (slope, slope_err, intercept).  The error combines the propagated point
    errors and, with more than two points, the scatter of the residuals (which measures
    nonlinearity as well as noise)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    dx = x - x.mean()
    sxx = (dx**2).sum()
    w = dx / sxx
    slope = (w[:, None] * y).sum(0) if y.ndim == 2 else (w * y).sum()
    icpt = y.mean(0) - slope * x.mean()
    var = np.zeros_like(np.asarray(slope, float))
    if yerr is not None:
        e = np.nan_to_num(np.asarray(yerr, float))
        var = var + ((w[:, None] * e) ** 2).sum(0) if y.ndim == 2 else var + ((w * e) ** 2).sum()
    if len(x) > 2:
        res = y - (icpt + np.multiply.outer(x, slope) if y.ndim == 2 else icpt + slope * x)
        var = var + (res**2).sum(0) / (len(x) - 2) / sxx
    return slope, np.sqrt(var), icpt


def named_moduli(C):
    """Named moduli of the SM matrix: B = C00, Lambda = C01, A = C10, Gamma = C11,
    G1 = C22, G2 = C33, Ke = (C23 + C32)/2, Ko = (C23 - C32)/2."""
    C = np.asarray(C, float)
    return dict(B=C[0, 0], Lambda=C[0, 1], A=C[1, 0], Gamma=C[1, 1], G1=C[2, 2],
                G2=C[3, 3], Ke=0.5 * (C[2, 3] + C[3, 2]), Ko=0.5 * (C[2, 3] - C[3, 2]))


def named_moduli_err(E):
    """Standard errors of :func:`named_moduli` from those of C (independent entries)."""
    E = np.asarray(E, float)
    h = 0.5 * np.hypot(E[2, 3], E[3, 2])
    return dict(B=E[0, 0], Lambda=E[0, 1], A=E[1, 0], Gamma=E[1, 1], G1=E[2, 2],
                G2=E[3, 3], Ke=h, Ko=h)


def fit_columns(x, base, runs, nblocks: int = 5):
    """Columns of C from per-period stresses.

    Parameters
    ----------
    x : ndarray (nlev,)
        Strain levels.
    base : ndarray (nlev, nper, ..., 4)
        Per-period stress components of the unstrained run, level by level.
    runs : dict mode -> ndarray (nlev, nper, ..., 4)
        The same for the run strained along basis strain ``mode``.
    nblocks : int
        Blocks of whole periods for the standard errors.

    Returns
    -------
    C, C_err, intercept : ndarray (..., 4, 4), NaN for unmeasured columns
    dmean, derr : ndarray (4, nlev, ..., 4): mean response (strained - baseline) and its
        block-averaging error at every level, NaN for unmeasured modes
    """
    base = np.asarray(base, float)
    nlev = base.shape[0]
    tail = base.shape[2:-1]
    dmean = np.full((4, nlev) + tail + (4,), np.nan)
    derr = np.full_like(dmean, np.nan)
    C = np.full(tail + (4, 4), np.nan)
    Cerr = np.full_like(C, np.nan)
    icpt = np.full_like(C, np.nan)
    xs = np.concatenate([[0.0], np.asarray(x, float)])
    for b, run in runs.items():
        d = np.asarray(run, float) - base                # (nlev, nper, ..., 4)
        for k in range(nlev):
            dmean[b, k], derr[b, k] = block_average(d[k], nblocks)
        ys = np.concatenate([np.zeros((1,) + tail + (4,)), dmean[b]]).reshape(nlev + 1, -1)
        es = np.concatenate([np.zeros((1,) + tail + (4,)), derr[b]]).reshape(nlev + 1, -1)
        s, e, c = fit_slope(xs, ys, es)
        C[..., :, b] = s.reshape(tail + (4,))
        Cerr[..., :, b] = e.reshape(tail + (4,))
        icpt[..., :, b] = c.reshape(tail + (4,))
    return C, Cerr, icpt, dmean, derr


@dataclass
class ElasticFit:
    """Result of :func:`fit_elastic_tensor` (read the fields; nothing is recomputed).

    C, C_err : (4, 4) rows = stress components s0..s3, columns = strains e0..e3
    intercept : (4, 4) intercepts of the fits (0 for a linear response)
    dmean, derr : (4, nlev, 4) mean response per mode and level, and its error
    prestress, prestress_err : (4,) time-averaged stress of the unstrained state
    linearity : dict mode -> dict(increments (nsteps, 4), spread (4,), worst, ok)
    C_regions, C_regions_err : (R, 4, 4) per region, or None
    """

    C: np.ndarray
    C_err: np.ndarray
    intercept: np.ndarray
    dmean: np.ndarray
    derr: np.ndarray
    prestress: np.ndarray
    prestress_err: np.ndarray
    linearity: dict
    C_regions: np.ndarray | None = None
    C_regions_err: np.ndarray | None = None
    region_prestress: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def moduli(self):
        return named_moduli(self.C)

    @property
    def moduli_err(self):
        return named_moduli_err(self.C_err)

    @property
    def linear(self) -> bool:
        return all(v["ok"] for v in self.linearity.values())


def _linearity(x, C, dmean, modes, tol):
    """Per-step increments of the response divided by the step: consistent with the
    fitted slope within ``tol`` (relative to the largest |C| of the column)?"""
    xs = np.concatenate([[0.0], x])
    rep = {}
    for b in modes:
        ys = np.vstack([np.zeros(4), dmean[b]])
        dx = np.diff(xs)
        ok = dx != 0
        inc = np.diff(ys, axis=0)[ok] / dx[ok, None]      # (nsteps, 4)
        scale = np.nanmax(np.abs(C[:, b]))
        spread = np.abs(inc - C[None, :, b]).max(0) / scale if scale > 0 else np.zeros(4)
        worst = int(np.argmax(spread))
        rep[b] = dict(increments=inc, spread=spread, worst=worst,
                      ok=bool(spread[worst] <= tol))
    return rep


def fit_elastic_tensor(series, nblocks: int = 5, linearity_tol: float = 0.2) -> ElasticFit:
    """Fit C (and per-region C) to a stress-strain series.

    The response at level k is the per-period stress of the strained run minus that of
    the baseline over the same periods; its mean and block error over ``nblocks`` blocks
    of whole periods give one point; column b of C is the least-squares slope of each
    stress component against strain through the points and the origin (the baseline).

    Parameters
    ----------
    series : StressStrainSeries
    nblocks : int
    linearity_tol : float
        Relative spread of the per-step increments above which a mode is flagged
        non-linear (``linearity[b]["ok"]`` False).
    """
    x = np.asarray(series.strains, float)
    C, Cerr, icpt, dmean, derr = fit_columns(x, series.baseline, series.runs, nblocks)
    pre, pre_err = block_average(np.asarray(series.baseline).reshape(-1, 4), nblocks)
    lin = _linearity(x, C, dmean, sorted(series.runs), linearity_tol)
    Cr = Crerr = rpre = None
    if series.region_baseline is not None:
        Cr, Crerr, _, _, _ = fit_columns(x, series.region_baseline, series.region_runs,
                                         nblocks)
        rb = np.asarray(series.region_baseline)
        rpre = block_average(rb.reshape(-1, *rb.shape[2:]), nblocks)[0]
    return ElasticFit(C=C, C_err=Cerr, intercept=icpt, dmean=dmean, derr=derr,
                      prestress=pre, prestress_err=pre_err, linearity=lin, C_regions=Cr,
                      C_regions_err=Crerr, region_prestress=rpre)
