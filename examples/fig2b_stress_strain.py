"""Fig. 2b of the paper: shear stresses 1 and 2 against pure shear 2, driven chiral
(eps = 0.6) vs passive (eps = 0) triangular lattice.

Writes docs/figures/fig2b_stress_strain.png and docs/figures/fig2b_moduli.json.
Same scene and protocol as ``chiralgran moduli`` with no arguments (~2 min on 2 cores):

    python examples/fig2b_stress_strain.py
"""
import os
import sys
import warnings

from chiralgran.cli import DEFAULT_SCENE as S
from chiralgran.measure import ElasticTensor
from chiralgran.build import lattice_scene
from chiralgran.results import plot_stress_strain, write_json

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "docs", "figures")


def measure(eps):
    atoms = lattice_scene(S["nx"], S["ny"], phi=S["phi"], eps=eps, mu=S["mu"], kt=S["kt"])
    et = ElasticTensor(amplitude=S["amplitude"], period=S["period"], dt=S["dt"],
                       step=S["step"], nsteps=S["nsteps"], relax=S["relax"],
                       average=S["average"], equilibrate=S["equilibrate"],
                       progress=sys.stderr.isatty())
    return et.compute(atoms)


if __name__ == "__main__":
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chiral, passive = measure(S["eps"]), measure(S["passive_eps"])
    for w in caught:
        print("warning:", w.message)
    for name, r in (("chiral", chiral), ("passive", passive)):
        print(f"== {name}\n{r.summary()}")
    plot_stress_strain([chiral, passive], [f"chiral eps={S['eps']:g}",
                                           f"passive eps={S['passive_eps']:g}"],
                       os.path.join(OUT, "fig2b_stress_strain.png"),
                       title=f"{chiral.n_particles} discs, phi={S['phi']}, kt={S['kt']:g}, "
                       f"gamma_d={S['amplitude']:g}, step {S['step']:g}")
    write_json(dict(chiral=chiral.to_dict(), passive=passive.to_dict()),
               os.path.join(OUT, "fig2b_moduli.json"))
