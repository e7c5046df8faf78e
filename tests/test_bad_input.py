"""Bad input raises an exception whose message names the problem and the fix."""
import json
import re
from pathlib import Path

import numpy as np
import pytest
from scenes import scene_text

import chiralgran as cg
from chiralgran.checkpoint import Checkpointer, CheckpointError, load_checkpoint
from chiralgran.checks import check_atoms, check_overlaps
from chiralgran.h5md import H5MDWriter, read_h5md


def lattice(nx=6, ny=6, phi=0.9, **calc):
    a = cg.build.triangular_lattice(nx, ny, phi)
    a.calc = cg.ChiralGranular(nthreads=1, **calc)
    return a


def two_discs(d, r=1.0):
    return cg.build.discs([[5.0, 5.0], [5.0 + d, 5.0]], r, (20.0, 20.0))


# ---------------------------------------------------------------------- particles
def test_positions_out_of_plane():
    with pytest.raises(ValueError, match=r"particle 1 is out of the plane.*positions\[:, 2\] = 0"):
        cg.build.discs([[0, 0, 0], [3, 0, 0.5]], 1.0, (10, 10))
    a = lattice()
    a.positions[4, 2] = 0.1
    with pytest.raises(ValueError, match="particle 4 is out of the plane"):
        cg.DrivenDynamics(a, 0.01)


def test_missing_radii():
    a = lattice()
    del a.arrays["radii"]
    with pytest.raises(ValueError, match=r"no 'radii' array.*chiralgran.build.discs"):
        a.get_forces()


@pytest.mark.parametrize("r", [0.0, -1.0])
def test_zero_or_negative_radius(r):
    with pytest.raises(ValueError, match=r"radii must be > 0.*particle 1.*set_array\('radii'"):
        cg.build.discs([[0, 0], [3, 0]], [1.0, r], (10, 10))


@pytest.mark.parametrize("m", [0.0, -2.0])
def test_zero_or_negative_mass(m):
    a = lattice()
    masses = a.get_masses()
    masses[2] = m
    a.set_masses(masses)
    with pytest.raises(ValueError, match=r"masses must be > 0; particle 2.*set_masses"):
        cg.DrivenDynamics(a, 0.01)
    with pytest.raises(ValueError, match="density must be finite and > 0"):
        cg.build.discs([[0, 0]], 1.0, (10, 10), density=m)


@pytest.mark.parametrize("what", ["positions", "momenta", "angles", "angular_velocities",
                                  "radii"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nonfinite_atoms(what, bad):
    a = lattice()
    if what == "momenta":
        p = a.get_momenta()
        p[3, 0] = bad
        a.set_momenta(p)
    else:
        a.arrays[what][3] = bad
    with pytest.raises(ValueError, match=rf"{what} contains NaN or inf.*fix the input"):
        cg.DrivenDynamics(a, 0.01)


def test_nonfinite_cell_and_builder_input():
    with pytest.raises(ValueError, match="cell contains NaN or inf"):
        cg.build.discs([[0, 0]], 1.0, (np.nan, 10))
    with pytest.raises(ValueError, match="positions contains NaN or inf"):
        cg.build.discs([[0, np.inf]], 1.0, (10, 10))
    with pytest.raises(ValueError, match="invalid cell.*positive area"):
        cg.build.discs([[0, 0]], 1.0, [[10, 0], [0, -10]])


@pytest.mark.parametrize("name", ["kn", "kt", "zeta_n", "zeta_t", "mu", "eps", "zeta",
                                  "zeta_r", "skin"])
def test_nonfinite_parameters(name):
    with pytest.raises(ValueError, match=name):
        cg.ChiralGranular(**{name: np.nan})


def test_nonfinite_dynamics_input():
    with pytest.raises(ValueError, match="timestep must be finite and > 0"):
        cg.DrivenDynamics(lattice(), np.nan)
    with pytest.raises(ValueError, match="drive amplitude must be finite"):
        cg.OscillatoryShear(np.inf, 1.0)
    with pytest.raises(ValueError, match="PointLoad force and torque must be finite"):
        cg.PointLoad([0], force=(np.nan, 0.0))


# ---------------------------------------------------------------------- parameters
@pytest.mark.parametrize("eps", [1.0, -1.0, 1.5, -3.0])
def test_eps_outside_open_interval(eps):
    with pytest.raises(ValueError, match=r"-1 < eps < 1.*must stay positive"):
        cg.ChiralGranular(eps=eps)


@pytest.mark.parametrize("name", ["mu", "kn", "kt", "zeta_n", "zeta_t", "zeta", "zeta_r"])
def test_negative_parameters(name):
    with pytest.raises(ValueError, match=rf"{name} must be finite and >.*pass a finite {name}"):
        cg.ChiralGranular(**{name: -0.1})


@pytest.mark.parametrize("bad", ["Flow", "fluid", None, 1])
def test_rotational_drag_frame_names_the_choices(bad):
    with pytest.raises(ValueError, match="rotational_drag must be 'flow'.*or 'lab'"):
        cg.ChiralGranular(rotational_drag=bad)
    calc = cg.ChiralGranular()
    with pytest.raises(ValueError, match="rotational_drag must be 'flow'"):
        calc.set(rotational_drag=bad)


def test_zero_kn():
    with pytest.raises(ValueError, match="kn must be finite and > 0"):
        cg.ChiralGranular(kn=0.0)


def test_timestep_above_stability_limit():
    a = lattice(kt=10.0)
    with pytest.raises(ValueError, match=r"exceeds the stability estimate.*use dt <="):
        cg.DrivenDynamics(a, 1.0)
    with pytest.warns(cg.TimestepWarning, match="above half the stability estimate"):
        cg.DrivenDynamics(lattice(kt=10.0), 0.1)


@pytest.mark.parametrize("drive", [cg.OscillatoryShear(0.01, 1.0), cg.SteadyShear(0.01)])
@pytest.mark.parametrize("pbc", [(True, False, False), (False, True, False)])
def test_shear_drive_needs_periodic_cell(drive, pbc):
    a = lattice()
    a.pbc = pbc
    with pytest.raises(ValueError, match=r"needs periodic x and y.*pbc = \(True, True, False\)"
                                         r".*BoundaryShear"):
        cg.DrivenDynamics(a, 0.01, drive=drive)


def test_boundary_shear_needs_open_y():
    with pytest.raises(ValueError, match=r"not periodic in y.*pbc = \(True, False, False\)"):
        cg.DrivenDynamics(lattice(), 0.01, drive=cg.BoundaryShear(0.01, 1.0))


INVERTS = "would invert or collapse the box.*smaller step"
NOT_FINITE = "contains NaN or inf: pass a finite"


@pytest.mark.parametrize("kw, msg", [({"F": [[-1.0, 0.0], [0.0, 1.0]]}, INVERTS),
                                     ({"F": [[1.0, 2.0], [1.0, 2.0]]}, INVERTS),
                                     ({"mode": 0, "magnitude": -3.0}, INVERTS),
                                     ({"F": [[np.nan, 0], [0, 1]]}, NOT_FINITE),
                                     ({"mode": 3, "magnitude": np.inf}, NOT_FINITE)])
def test_bad_strain_step_leaves_the_box(kw, msg):
    dyn = cg.DrivenDynamics(lattice(), 0.01)
    before = dyn.atoms.cell.array.copy()
    with pytest.raises(ValueError, match=msg):
        dyn.apply_strain(**kw)
    assert np.array_equal(dyn.atoms.cell.array, before)


# ---------------------------------------------------------------------- overlaps
def test_initial_overlap_check():
    assert check_overlaps(two_discs(1.5)) == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"particles 0 and 1 overlap by 0\.8 = 0\.8 x the "
                                         r"smaller radius.*allowed 0\.5.*Lower the packing"):
        check_atoms(two_discs(1.2), max_overlap=0.5)
    assert check_atoms(two_discs(1.2))            # off unless asked for
    # across a periodic boundary
    a = cg.build.discs([[0.3, 5.0], [19.5, 5.0]], 1.0, (20.0, 20.0))
    with pytest.raises(ValueError, match="particles 0 and 1 overlap"):
        check_overlaps(a, 0.5)
    a.pbc = (False, True, False)
    assert check_overlaps(a, 0.5) == 0.0
    # a tilted (sheared) cell
    a = cg.build.discs([[0.5, 0.5], [19.8 + 5.0, 19.5]], 1.0, [[20, 0], [5, 20]])
    with pytest.raises(ValueError, match="overlap"):
        check_overlaps(a, 0.5)
    # a dense lattice is fine
    assert 0 < check_overlaps(cg.build.triangular_lattice(6, 6, 0.95)) < 0.1


def test_dynamics_rejects_initial_overlap():
    a = two_discs(0.9)
    a.calc = cg.ChiralGranular()
    with pytest.raises(ValueError, match=r"overlap by 1\.1 = 1\.1 x.*allowed 0\.5"):
        cg.DrivenDynamics(a, 0.01)
    a = two_discs(1.2)
    a.calc = cg.ChiralGranular()
    cg.DrivenDynamics(a, 0.01, initial_overlap=None)


# ---------------------------------------------------------------------- checkpoints
def test_bad_checkpoints(tmp_path):
    dyn = cg.DrivenDynamics(lattice(), 0.01)
    path = dyn.checkpoint(tmp_path / "c.ckpt")
    raw = Path(path).read_bytes()
    (tmp_path / "t.ckpt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt.*earlier checkpoint"):
        cg.DrivenDynamics.from_checkpoint(tmp_path / "t.ckpt")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta"]).decode())
    meta["format_version"] = [0, 3]
    data["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / "v.npz", **data)
    with pytest.raises(CheckpointError, match=r"format version 0\.3.*reads formats 1\.x and 2\.x"):
        cg.DrivenDynamics.from_checkpoint(tmp_path / "v.npz")


# ---------------------------------------------------------------------- blow-up
def test_blow_up_keeps_last_good_outputs(tmp_path):
    a = cg.build.triangular_lattice(8, 8, 0.95)
    rng = np.random.default_rng(1)
    v = np.zeros((len(a), 3))
    v[:, :2] = rng.normal(0, 0.05, (len(a), 2))
    a.set_velocities(v)
    a.calc = cg.ChiralGranular(eps=0.3, zeta_n=0.0, zeta_t=0.0, nthreads=1)
    dyn = cg.DrivenDynamics(a, 1.0, drive=cg.OscillatoryShear(0.05, 10.0),
                            check_timestep=False)
    ck = Checkpointer(tmp_path / "run.ckpt", dyn)
    w = H5MDWriter(tmp_path / "run.h5", a, dyn=dyn)
    dyn.attach(ck, interval=50)
    dyn.attach(w, interval=20)
    with pytest.raises(cg.SimulationError, match=r"step (\d+): .*particles \d+ and \d+.*"
                                                 r"reduce dt") as info:
        dyn.run(5000)
    failed = int(info.value.args[0].split(":")[0].split()[1])
    assert 0 < failed < 5000 and dyn.nsteps == failed
    w.close()
    meta, st = load_checkpoint(ck.path)
    assert meta["dynamics"]["nsteps"] == ck.last_step == 50 * (failed // 50)
    assert all(np.all(np.isfinite(st[k])) for k in ("pos", "vel", "theta", "omega"))
    frames = read_h5md(tmp_path / "run.h5")
    assert frames[-1].info["step"] == 20 * (failed // 20)
    assert all(np.all(np.isfinite(f.positions)) for f in frames)
    # the last good checkpoint resumes
    again = cg.DrivenDynamics.from_checkpoint(ck.path)
    assert again.nsteps == ck.last_step


# ---------------------------------------------------------------------- scene files, CLI
GOOD_SCENE = scene_text(
    model="nthreads = 1\n", run="dt = 0.05\nsteps = 100\nmax_overlap = 1.0\n",
    output='h5md = "run.h5"\ninterval = 50\ncheckpoint = "run.ckpt"\n')


@pytest.fixture
def run_folder(tmp_path, capsys):
    """A folder holding the outputs of a good run (run.h5, run.ckpt)."""
    from chiralgran import cli
    (tmp_path / "scene.toml").write_text(GOOD_SCENE)
    assert cli.main(["run", str(tmp_path / "scene.toml"), "-q"]) == 0
    capsys.readouterr()
    return tmp_path


def _edit(old, new):
    assert old in GOOD_SCENE
    return GOOD_SCENE.replace(old, new)


BAD_SCENES = [   # (scene text or bytes, what the one-line message must say)
    (b"\x89HDF\r\n\x1a\n\x00\xff\xfe garbage",
     r"scene\.toml is not a TOML scene file: byte \d+ is not UTF-8"),
    (_edit("nx = 6\nny = 6", "nx = 100000\nny = 100000"),
     (r"scene\.lattice: nx x ny = 10000000000 discs need about 20 TB of memory, this "
      r"machine has .* available .*; reduce nx and ny")),
    (_edit("nx = 6", "nx = 1e11"), r"scene\.lattice\.nx must be an integer"),
    (_edit("nx = 6", "nx = 100000000000"), r"scene\.lattice: .* discs need about .*reduce nx"),
    (_edit("ny = 6", "ny = 5"), r"scene\.lattice\.ny must be even"),
    (_edit("phi = 0.93", "phi = 1.2"), r"scene\.lattice\.phi: packing fraction must be in"),
    (_edit("max_overlap = 1.0", "max_overlap = -1"), r"scene\.run\.max_overlap must be > 0"),
    (_edit("amplitude = 0.08", "amplitude = -0.08"),
     r"scene\.drive\.amplitude must be >= 0.*phase \+ pi"),
    (_edit("period = 10.0", "period = 0.125"),
     r"scene\.drive\.period = 0\.125 is 2\.5 time steps .*whole number of steps"),
    (_edit("period = 10.0", "period = 0.0"), r"scene\.drive\.period must be > 0"),
    (_edit("kt = 10.0", "kt = -1.0"), r"scene\.model\.kt: kt must be"),
    (_edit("eps = 0.3", "eps = 1.5"), r"scene\.model\.eps: chirality eps must satisfy"),
    (_edit("dt = 0.05", "dt = 2.0"),
     r"scene\.run\.dt: timestep 2 exceeds .*set `check_timestep = false` in \[run\]"),
]


@pytest.mark.parametrize("text, msg", BAD_SCENES)
def test_bad_scene_is_refused_before_any_write(run_folder, capsys, text, msg):
    """Exit 2, one line naming the key and the fix, and (even with --overwrite) the files of
    the earlier run byte-identical."""
    from h5compare import snapshot

    from chiralgran import cli
    scene = run_folder / "scene.toml"
    (scene.write_bytes if isinstance(text, bytes) else scene.write_text)(text)
    before = snapshot(run_folder)
    assert cli.main(["run", str(scene), "--overwrite", "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("chiralgran: error: "), err
    assert re.search(msg, err), err
    assert "check_timestep=False" not in err and "Traceback" not in err
    assert snapshot(run_folder) == before


@pytest.mark.parametrize("argv, msg", [
    (["resume", "run.h5"], r"run\.h5 is not a chiralgran checkpoint \(an HDF5 file"),
    (["resume", "scene.toml"], r"scene\.toml is not a chiralgran checkpoint \(a text file\)"),
    (["view", "scene.toml", "-o", "x.png"], r"scene\.toml is not a file chiralgran can draw"),
    (["view", "run.h5", "--frame", "99999", "-o", "x.png"],
     r"--frame 99999 is out of range: run\.h5 has 3 frames \(0 \.\. 2, or -1 for the last\)"),
    (["view", "run.ckpt", "--color", "dangle", "-o", "x.png"],
     r"--color dangle is the angle change between frames and run\.ckpt has one frame"),
    (["view", "run.h5", "--gif", "x.avi"], r"animation file must end in \.gif or \.mp4"),
    (["view", "run.h5", "--gif", "x.gif", "--frames", "a:b"], r"--frames 'a:b' is not a slice"),
    (["info", "nothing.h5"], r"nothing\.h5 does not exist"),
])
def test_bad_files_and_arguments_give_one_line(run_folder, capsys, monkeypatch, argv, msg):
    from h5compare import snapshot

    from chiralgran import cli
    monkeypatch.chdir(run_folder)
    before = snapshot(run_folder)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(msg, err), err
    assert "pickle" not in err and "Traceback" not in err
    assert snapshot(run_folder) == before


def test_timestep_warning_is_one_line_naming_the_key(tmp_path, capsys):
    from chiralgran import cli
    scene = tmp_path / "scene.toml"
    scene.write_text(_edit("dt = 0.05", "dt = 0.1"))
    assert cli.main(["run", str(scene), "--steps", "20", "-q"]) == 0
    err = capsys.readouterr().err
    assert re.fullmatch(r"chiralgran: warning: scene\.run\.dt: timestep 0\.1 is above half "
                        r"the stability estimate [^\n]*\n", err), err


@pytest.mark.parametrize("make, match", [
    (lambda a: cg.DrivenDynamics(a, 0.01, max_overlap=0.0), "max_overlap must be finite and > 0"),
    (lambda a: cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(-1e-3, 1.0)),
     "amplitude must be >= 0.*phase=pi"),
    (lambda a: cg.DrivenDynamics(a, 0.01, drive=cg.OscillatoryShear(1e-3, 0.025)),
     "only 2.5 time steps.*use dt <= 0.00625"),
])
def test_dynamics_refuses_bad_drive_and_limits(make, match):
    """The Python API refuses what the scene files refuse: a non-positive overlap limit, a
    negative drive amplitude (say what it means), a period of a few steps."""
    atoms = cg.build.lattice_scene(4, 4)
    with pytest.raises(ValueError, match=match):
        make(atoms)
