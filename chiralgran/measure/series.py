"""The stress-strain series of the step-strain protocol: what a measurement records.

A :class:`StressStrainSeries` holds the per-period time-averaged stresses of the baseline
run and of every strained run, with the protocol and model that produced them; it can be
saved to JSON and loaded back, and :func:`chiralgran.measure.fit_elastic_tensor` fits it.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["StressStrainSeries"]

SCHEMA = "chiralgran.stress_strain_series/1"


def _arr(x):
    return None if x is None else np.asarray(x, float)


@dataclass
class StressStrainSeries:
    """Per-period stresses of the step-strain protocol (SM "Measurement protocol").

    Attributes
    ----------
    strains : ndarray (nlev,)
        Strain levels x_k = levels[k] * step.
    baseline : ndarray (nlev, nper, 4)
        Stress components (s0..s3) of the unstrained run averaged over each drive period,
        over the averaging window of every level.
    runs : dict int -> ndarray (nlev, nper, 4)
        The same for the run strained along basis strain e_mode.
    baseline_spin : ndarray (nlev, nper)
        Mean spin of the discs over each period of the baseline windows.
    region_baseline, region_runs : ndarray (nlev, nper, R, 4) and dict, optional
        The same per region (``ElasticTensor(regions=...)``).
    protocol, parameters : dict
        The protocol and the calculator parameters.
    n_particles : int
    particle_spin : ndarray (N,)
        Omega_i over the baseline run.
    y0 : ndarray (N,)
        y of every disc in the reference state (for layer profiles).
    contacts : dict
        mean_fn (mean |f_n| over closed contacts of the reference state), bond (mean
        bond length), ncontacts.
    """

    strains: np.ndarray
    baseline: np.ndarray
    runs: dict
    baseline_spin: np.ndarray
    protocol: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    n_particles: int = 0
    particle_spin: np.ndarray | None = None
    y0: np.ndarray | None = None
    contacts: dict = field(default_factory=dict)
    region_baseline: np.ndarray | None = None
    region_runs: dict | None = None

    @property
    def modes(self):
        """Measured basis strains (sorted)."""
        return tuple(sorted(self.runs))

    def to_dict(self) -> dict:
        """JSON-ready dict (lists); :meth:`from_dict` inverts it."""
        def ls(a):
            return None if a is None else np.asarray(a).tolist()
        return dict(
            schema=SCHEMA, strains=ls(self.strains), baseline=ls(self.baseline),
            runs={str(b): ls(r) for b, r in self.runs.items()},
            baseline_spin=ls(self.baseline_spin), protocol=self.protocol,
            parameters=self.parameters, n_particles=int(self.n_particles),
            particle_spin=ls(self.particle_spin), y0=ls(self.y0), contacts=self.contacts,
            region_baseline=ls(self.region_baseline),
            region_runs=None if self.region_runs is None else
            {str(b): ls(r) for b, r in self.region_runs.items()})

    @classmethod
    def from_dict(cls, d: dict) -> "StressStrainSeries":
        if d.get("schema") != SCHEMA:
            raise ValueError(f"not a chiralgran stress-strain series (schema "
                             f"{d.get('schema')!r}, expected {SCHEMA!r})")
        rr = d.get("region_runs")
        return cls(strains=_arr(d["strains"]), baseline=_arr(d["baseline"]),
                   runs={int(b): _arr(r) for b, r in d["runs"].items()},
                   baseline_spin=_arr(d["baseline_spin"]), protocol=d.get("protocol", {}),
                   parameters=d.get("parameters", {}), n_particles=d.get("n_particles", 0),
                   particle_spin=_arr(d.get("particle_spin")), y0=_arr(d.get("y0")),
                   contacts=d.get("contacts", {}),
                   region_baseline=_arr(d.get("region_baseline")),
                   region_runs=None if rr is None else {int(b): _arr(r) for b, r in rr.items()})

    def save(self, path: str) -> str:
        """Write the series as JSON (exact: floats as repr); returns the path.  The file
        is written to a temporary name and renamed, so an interrupted save leaves no
        partial file."""
        path = os.fspath(path)
        tmp = path + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(self.to_dict(), fh)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str) -> "StressStrainSeries":
        with open(path) as fh:
            return cls.from_dict(json.load(fh))
