"""Files the field's tools open: GSD (gsd.hoomd, freud, OVITO, MDAnalysis), H5MD embedded
in 3D (MDAnalysis), ``chiralgran export``.  The OVITO and MDAnalysis checks run where
those packages are installed (``pip install ovito MDAnalysis``)."""
import os

import numpy as np
import pytest
from h5compare import assert_same_gsd

import chiralgran as cg
from chiralgran import cli
from chiralgran.h5md import H5MDWriter, read_h5md

gsd_hoomd = pytest.importorskip("gsd.hoomd", reason="GSD needs the gsd package (test extra)")
from chiralgran.gsd import GSDReader, GSDWriter, read_gsd  # noqa: E402


def driven(n=6, F=None):
    """A driven lattice; ``F`` strains the cell (a general F tilts and rotates it)."""
    a = cg.build.triangular_lattice(n, n, 0.9)
    rng = np.random.default_rng(5)
    v = np.zeros((len(a), 3))
    v[:, :2] = rng.normal(0, 0.05, (len(a), 2))
    a.set_velocities(v)
    a.calc = cg.ChiralGranular(eps=0.3, zeta_n=0.5, nthreads=1)
    dyn = cg.DrivenDynamics(a, 0.05, drive=cg.OscillatoryShear(0.08, 10.0),
                            loads=[cg.PointLoad([2], force=(1e-3, 0.0), torque=1e-4)])
    dyn.run(30)
    if F is not None:
        dyn.apply_strain(F=F)
    return dyn


ROTATING = [[1.0, 0.1], [0.05, 1.0]]          # the cell's first vector leaves the x axis


@pytest.mark.parametrize("F", [None, ROTATING])
def test_gsd_frame_is_the_hoomd_schema_of_the_discs(tmp_path, F):
    """Box, positions, images, diameters, orientations and angular momenta of the GSD
    frame, computed here from the cell geometry (not through chiralgran.gsd's code)."""
    dyn = driven(F=F)
    a = dyn.atoms
    path = tmp_path / "run.gsd"
    with GSDWriter(path, a, dyn=dyn, precision="double") as w:
        w.write()
    H = a.cell.array[:2, :2]
    la = np.linalg.norm(H[0])
    area = abs(np.linalg.det(H))
    Lx, Ly, xy = la, area / la, float(H[0] @ H[1]) / la / (area / la)
    phi = np.arctan2(H[0, 1], H[0, 0])
    assert (phi != 0) == (F is not None)
    R = np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])
    with gsd_hoomd.open(path) as t:
        f = t[0]
    assert f.configuration.dimensions == 2 and f.configuration.step == 30
    assert np.allclose(f.configuration.box, [Lx, Ly, 0, xy, 0, 0], rtol=1e-6)
    p = f.particles
    assert p.N == len(a) and list(p.types) == ["disc"]
    assert np.array_equal(p.diameter, 2 * a.arrays["radii"])
    a1, a2 = np.array([Lx, 0.0]), np.array([xy * Ly, Ly])
    unwrapped = p.position[:, :2] + p.image[:, :1] * a1 + p.image[:, 1:2] * a2
    assert np.allclose(unwrapped + (a1 + a2) / 2, a.positions[:, :2] @ R.T, atol=1e-12)
    assert np.all(np.abs(p.position[:, 2]) == 0)
    frac = np.linalg.solve(np.array([a1, a2]).T, p.position[:, :2].T).T
    assert np.all((frac >= -0.5 - 1e-12) & (frac < 0.5 + 1e-12))      # inside the box
    th = a.arrays["angles"] - phi
    assert np.allclose(p.orientation, np.column_stack(
        [np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)]), atol=1e-15)
    inertia = 0.5 * a.get_masses() * a.arrays["radii"] ** 2
    L = inertia * a.arrays["angular_velocities"]
    assert np.allclose(p.moment_inertia[:, 2], inertia)
    # HOOMD's conjugate quaternion momentum; its body-frame angular momentum is I omega
    assert np.allclose(p.angmom[:, 0] * -np.sin(th / 2) + p.angmom[:, 3] * np.cos(th / 2),
                       2 * L, atol=1e-15)
    assert np.allclose(p.velocity[:, :2], a.get_velocities()[:, :2] @ R.T, atol=1e-15)
    assert np.array_equal(f.log["particles/chiralgran/angular_velocity"],
                          a.arrays["angular_velocities"])
    # freud reads the box as the same 2D area
    freud = pytest.importorskip("freud")
    box = freud.box.Box.from_box(f.configuration.box, dimensions=2)
    assert box.is2D and box.volume == pytest.approx(area, rel=1e-6)


@pytest.mark.parametrize("precision, tol", [("double", 1e-12), ("single", 1e-6)])
def test_gsd_reads_back_as_the_atoms(tmp_path, precision, tol):
    dyn = driven(F=ROTATING)
    with GSDWriter(tmp_path / "a.gsd", dyn.atoms, dyn=dyn, precision=precision) as w:
        w.write()
    b, a = read_gsd(tmp_path / "a.gsd", -1), dyn.atoms
    assert np.allclose(b.positions, a.positions, rtol=0, atol=tol * 20)
    assert np.allclose(b.get_velocities(), a.get_velocities(), rtol=0, atol=tol)
    assert np.allclose(b.cell.array, a.cell.array, rtol=0, atol=1e-14)   # exact box logged
    for key in ("radii", "angles", "angular_velocities"):
        assert np.array_equal(b.arrays[key], a.arrays[key]), key
    assert np.allclose(b.get_forces(), a.get_forces(), rtol=0, atol=1e-15)   # float64 log
    assert b.info["step"] == 30 and b.info["time"] == pytest.approx(1.5)
    with GSDReader(tmp_path / "a.gsd") as r:
        assert r.parameters["loads"][0]["indices"] == [2]       # point loads recorded
        assert r.parameters["calculator"]["eps"] == 0.3


def test_gsd_append_after_checkpoint_equals_the_uninterrupted_run(tmp_path):
    dyn = driven()
    w = GSDWriter(tmp_path / "a.gsd", dyn.atoms, dyn=dyn)
    dyn.attach(w, interval=10)
    dyn.run(30)
    ck = dyn.checkpoint(tmp_path / "c.ckpt")
    dyn.run(25)                     # frames at 70, 80 come after the checkpoint (at 60)
    w.close()
    back = cg.DrivenDynamics.from_checkpoint(ck)
    w = GSDWriter(tmp_path / "a.gsd", back.atoms, dyn=back, mode="a")
    back.attach(w, interval=10)
    back.run(50)
    w.close()
    ref = driven()
    wr = GSDWriter(tmp_path / "ref.gsd", ref.atoms, dyn=ref)
    ref.attach(wr, interval=10)
    ref.run(80)
    wr.close()
    assert assert_same_gsd(tmp_path / "a.gsd", tmp_path / "ref.gsd") == 8   # steps 40..110


def test_gsd_in_ovito(tmp_path):
    ovito_io = pytest.importorskip("ovito.io", reason="pip install ovito")
    dyn = driven(F=[[1.0, 0.1], [0.0, 1.0]])
    for precision in ("single", "double"):
        path = tmp_path / f"{precision}.gsd"
        with GSDWriter(path, dyn.atoms, dyn=dyn, precision=precision) as w:
            w.write()
        data = ovito_io.import_file(str(path)).compute(0)
        H = dyn.atoms.cell.array
        assert data.cell.is2D
        assert np.allclose(data.cell[:2, :2].T, H[:2, :2], atol=1e-5)       # tilt
        assert np.allclose(data.particles["Radius"], dyn.atoms.arrays["radii"])
        pos = np.asarray(data.particles.positions)[:, :2] - data.cell[:2, 3]
        frac = np.linalg.solve(H[:2, :2].T, (pos - dyn.atoms.positions[:, :2]).T).T
        assert np.allclose(frac, np.round(frac), atol=1e-5)        # same up to images
        assert np.allclose(data.particles["chiralgran_angular_velocity"],
                           dyn.atoms.arrays["angular_velocities"])
        assert data.attributes["Timestep"] == 30


def test_mdanalysis_reads_h5md_embedded_in_3d_and_gsd(tmp_path):
    mda = pytest.importorskip("MDAnalysis", reason="pip install MDAnalysis")
    dyn = driven()
    w = H5MDWriter(tmp_path / "run3d.h5", dyn.atoms, dyn=dyn, dimension=3)
    dyn.attach(w, interval=10)
    dyn.run(30)
    w.close()
    with GSDWriter(tmp_path / "run.gsd", dyn.atoms, dyn=dyn) as g:
        g.write()
    u = mda.Universe.empty(len(dyn.atoms), trajectory=True)
    u.load_new(str(tmp_path / "run3d.h5"), format="H5MD", convert_units=False)
    assert len(u.trajectory) == 3                      # steps 40, 50, 60
    ts = u.trajectory[-1]
    a = dyn.atoms
    assert np.allclose(ts.positions, a.positions, atol=1e-5)           # float32 inside
    assert np.allclose(ts.velocities[:, :2], a.get_velocities()[:, :2], atol=1e-6)
    H = a.cell.array
    gamma = np.degrees(np.arccos(H[0] @ H[1] / np.linalg.norm(H[0]) / np.linalg.norm(H[1])))
    assert np.allclose(ts.dimensions, [np.linalg.norm(H[0]), np.linalg.norm(H[1]), 1, 90, 90,
                                       gamma], rtol=1e-5)
    assert ts.data["strain"] == pytest.approx(float(dyn.drive.g(dyn.get_time())[0]))
    # the 3D embedding reads back in chiralgran as the 2D file does
    assert np.array_equal(read_h5md(tmp_path / "run3d.h5", -1).positions, a.positions)
    ug = mda.Universe(str(tmp_path / "run.gsd"))
    assert len(ug.atoms) == len(a)
    assert ug.dimensions[:2] == pytest.approx([np.linalg.norm(H[0]), H[1, 1]], rel=1e-5)


def test_cli_export_to_extxyz_and_gsd(tmp_path, capsys, monkeypatch):
    import ase.io
    dyn = driven()
    w = H5MDWriter(tmp_path / "run.h5", dyn.atoms, dyn=dyn)
    dyn.attach(w, interval=10)
    dyn.run(50)
    w.close()
    monkeypatch.chdir(tmp_path)
    assert cli.main(["export", "run.h5", "--to", "run.extxyz", "--frames", "::2", "-q"]) == 0
    assert cli.main(["export", "run.h5", "--to", "run.gsd", "--precision", "double",
                     "-q"]) == 0
    assert cli.main(["export", "run.h5", "--to", "run.gsd", "-q"]) == 2       # exists
    assert "--overwrite" in capsys.readouterr().err
    h5 = read_h5md("run.h5")
    xyz = ase.io.read("run.extxyz", ":")
    assert [f.info["step"] for f in xyz] == [40, 60, 80] == [f.info["step"] for f in h5[::2]]
    for x, h in zip(xyz, h5[::2]):
        assert np.array_equal(x.positions, h.positions)
        assert np.array_equal(x.arrays["angles"], h.arrays["angles"])
    g = read_gsd("run.gsd")
    assert [f.info["step"] for f in g] == [f.info["step"] for f in h5] == [40, 50, 60, 70, 80]
    assert all(np.allclose(x.positions, h.positions, atol=1e-12) for x, h in zip(g, h5))
    assert cli.main(["info", "run.gsd", "--json"]) == 0
    assert '"frames": 5' in capsys.readouterr().out
    assert not os.path.exists("run.extxyz.tmp")
