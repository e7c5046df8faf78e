"""Fig. 2b of the paper: shear stresses 1 and 2 against pure shear 2, driven chiral
(eps = 0.6) vs passive (eps = 0) triangular lattice.

Writes fig2b_stress_strain.png and fig2b_moduli.json (the schema of ``chiralgran moduli``'s
moduli.json, docs/data.md) to --out (default figures/ in the working folder;
docs: ``--out docs/figures``).  Same scene and protocol as ``chiralgran moduli`` with no
arguments.  ~20 s (measured 21 s):

    python examples/fig2b_stress_strain.py [--out docs/figures]
"""
import argparse
import os
import sys
import time
import warnings

from _common import OUT_DIR

from chiralgran.build import lattice_scene
from chiralgran.cli import DEFAULT_SCENE as S
from chiralgran.cli import moduli_record
from chiralgran.measure import ElasticTensor
from chiralgran.results import plot_stress_strain, write_json


def measure(eps):
    atoms = lattice_scene(S["nx"], S["ny"], phi=S["phi"], eps=eps, mu=S["mu"], kt=S["kt"])
    et = ElasticTensor(amplitude=S["amplitude"], period=S["period"], dt=S["dt"],
                       step=S["step"], nsteps=S["nsteps"], relax=S["relax"],
                       average=S["average"], equilibrate=S["equilibrate"],
                       progress=sys.stderr.isatty())
    return et.compute(atoms)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=OUT_DIR, help="output folder (default %(default)s)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chiral, passive = measure(S["eps"]), measure(S["passive_eps"])
    for w in caught:
        print("warning:", w.message)
    for name, r in (("chiral", chiral), ("passive", passive)):
        print(f"== {name}\n{r.summary()}")
    os.makedirs(args.out, exist_ok=True)
    png = os.path.join(args.out, "fig2b_stress_strain.png")
    plot_stress_strain([chiral, passive], [f"chiral eps={S['eps']:g}",
                                           f"passive eps={S['passive_eps']:g}"], png,
                       title=f"{chiral.n_particles} discs, phi={S['phi']}, kt={S['kt']:g}, "
                       f"gamma_d={S['amplitude']:g}, step {S['step']:g}")
    js = os.path.join(args.out, "fig2b_moduli.json")
    write_json(moduli_record(chiral, passive, dict(S, script="examples/fig2b_stress_strain.py"),
                             caught, time.perf_counter() - t0), js)
    print(f"wrote {png} and {js} ({time.perf_counter() - t0:.0f} s)")
