"""Protocol checks behind three statements of docs/validation.md.

Each block changes one protocol or numerical setting of the 4x4 default scene (eps = 0.6,
kt = 10, phi = 0.92, gamma_d = 1e-3, T_d = 1) and prints what stays and what moves:

  A. C30 right after a dilation step: relax 0, 1, 2, 5, 20 periods, average 2 periods,
     step 1e-4 (is C30 a slow relaxation?  "C30 (protocol) against one change at a time");
  B. the SM drag case zeta = zeta_r = 100 (flow-frame rotational drag) at dt = 0.01, 0.005,
     0.0025 (is the torque-density prestress converged in the time step?  "Drag");
  C. the locked state at eps = 0.1: step 1e-7 / 1e-6, relax 20 / 200, average 20 / 100,
     equilibrate 200 / 1000 periods (is its Ko a protocol artefact?  "Open discrepancies",
     item 7), with eps = 0 for comparison;
  D. the drive phase at which each step is applied: 0, 1/8, 1/4, 1/2, 3/4 of a period
     (does C30 depend on it?  "C30 (protocol) against one change at a time").

Prints one line per run; writes figures/protocol_checks.json (docs: ``--out
docs/figures/protocol_checks.json``).  ~15 s on one core (measured 15 s):

    nice python examples/protocol_checks.py [--only A|B|C|D]
"""
import argparse
import time
import warnings

from chiralgran.measure import ElasticTensor, steps_per_period
from chiralgran.build import lattice_scene

from _common import default_out, write_data

OUT = default_out("protocol_checks", ".json")


class PhaseShiftedSteps(ElasticTensor):
    """The protocol with each step applied at drive phase ``phase`` (fraction of a period):
    run phase * T, step, run the rest of the period, then relax and average as usual.  The
    extra period per level shifts the strained run by whole periods against the baseline,
    which does not matter in a periodic state."""

    phase = 0.0

    def _apply_step(self, dyn, mode, magnitude):
        nsp = steps_per_period(self.period, self.dt)
        k = int(round(self.phase * nsp))
        if k:
            dyn.run(k)
        F = dyn.apply_strain(mode, magnitude)
        if nsp - k:
            dyn.run(nsp - k)
        return F


def run(modes, scene=None, phase=None, **protocol):
    """ElasticTensor on the 4x4 default scene; ``scene`` overrides lattice_scene options,
    ``phase`` applies the steps at that drive phase (:class:`PhaseShiftedSteps`)."""
    p = dict(amplitude=1e-3, period=1.0, dt=0.01, step=1e-6, nsteps=4, relax=10, average=10,
             equilibrate=100)
    p.update(protocol)
    if phase is None:
        et = ElasticTensor(modes=modes, **p)
    else:
        et = PhaseShiftedSteps(modes=modes, **p)
        et.phase = phase
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        et.compute(lattice_scene(4, 4, **dict(dict(eps=0.6, kt=10.0), **(scene or {}))))
    m = et.moduli
    return dict(protocol=p, scene=scene or {}, Omega=et.Omega, tau0=float(et.prestress[1]),
                C=et.C, G1=m["G1"], G2=m["G2"], Ke=m["Ke"], Ko=m["Ko"], A=m["A"],
                Ko_over_G=et.Ko_over_G, linear=bool(et.linear))


def block_a():
    out = []
    for relax in (0, 1, 2, 5, 20):
        r = run((0,), step=1e-4, relax=relax, average=2)
        out.append(r)
        print(f"A relax={relax:3d}: C00={r['C'][0, 0]:.4f} A={r['C'][1, 0]:+.2e} "
              f"C20={r['C'][2, 0]:+.4f} C30={r['C'][3, 0]:+.4f} linear={r['linear']}",
              flush=True)
    return out


def block_b():
    out = []
    for dt in (0.01, 0.005, 0.0025):
        r = run((0, 2, 3), scene=dict(zeta=100.0, zeta_r=100.0), dt=dt)
        out.append(r)
        print(f"B dt={dt}: Omega={r['Omega']:+.4e} tau0={r['tau0']:+.4e} A={r['A']:+.4f} "
              f"Ko/G={r['Ko_over_G']:+.4f} G1={r['G1']:.4f} G2={r['G2']:.4f} "
              f"C30={r['C'][3, 0]:+.4f} linear={r['linear']}", flush=True)
    return out


def block_c():
    out = []
    for eps in (0.1, 0.0):
        for step, relax, average, equilibrate in ((1e-7, 20, 20, 200), (1e-6, 20, 20, 200),
                                                  (1e-6, 200, 100, 200),
                                                  (1e-6, 200, 100, 1000)):
            r = run((2, 3), scene=dict(eps=eps), step=step, relax=relax, average=average,
                    equilibrate=equilibrate)
            out.append(r)
            print(f"C eps={eps} step={step:g} relax={relax} average={average} "
                  f"equilibrate={equilibrate}: Omega={r['Omega']:+.2e} G1={r['G1']:.4f} "
                  f"G2={r['G2']:.4f} Ke={r['Ke']:+.4f} Ko={r['Ko']:+.4f} "
                  f"linear={r['linear']}", flush=True)
    return out


def block_d():
    out = []
    for phase in (0.0, 0.125, 0.25, 0.5, 0.75):
        r = run((0, 2, 3), phase=phase)
        r["phase"] = phase
        out.append(r)
        print(f"D phase={phase}: G1={r['G1']:.4f} G2={r['G2']:.4f} "
              f"Ko/G={r['Ko_over_G']:+.4f} C30={r['C'][3, 0]:+.4f} C20={r['C'][2, 0]:+.4f} "
              f"A={r['A']:+.1e} linear={r['linear']}", flush=True)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("A", "B", "C", "D"), help="run one block")
    ap.add_argument("--out", default=OUT, help="JSON path")
    args = ap.parse_args()
    t0 = time.time()
    data = {}
    for key, fn in (("A", block_a), ("B", block_b), ("C", block_c), ("D", block_d)):
        if args.only in (None, key):
            data[key] = fn()
    write_data(args.out, data, t0)


if __name__ == "__main__":
    main()
