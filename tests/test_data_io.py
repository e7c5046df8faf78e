"""H5MD trajectories, extxyz export, the quick-look viewer and the data CLI."""
import json
import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
from scenes import scene_text

import chiralgran as cg
from chiralgran import cli_data
from chiralgran.export import write_extxyz
from chiralgran.h5md import H5MDReader, H5MDWriter, read_h5md
from chiralgran.scene import SceneError, load_scene, parse_scene


def make(n=6):
    a = cg.build.triangular_lattice(n, n, 0.93)
    rng = np.random.default_rng(3)
    v = np.zeros((len(a), 3))
    v[:, :2] = rng.normal(0, 0.05, (len(a), 2))
    a.set_velocities(v)
    a.calc = cg.ChiralGranular(eps=0.3, zeta_n=0.5, nthreads=1)
    return cg.DrivenDynamics(a, 0.05, drive=cg.OscillatoryShear(0.08, 10.0))


# ---------------------------------------------------------------------- H5MD
def test_h5md_layout_and_roundtrip(tmp_path):
    dyn = make()
    path = tmp_path / "run.h5"
    w = H5MDWriter(path, dyn.atoms, dyn=dyn, contacts=True, compression="lzf",
                   observables={"stress": lambda a: a.calc.get_stress_full(a)})
    dyn.attach(w, interval=20)
    dyn.run(200)
    w.close()
    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "chiralgran"
        box = f["particles/all/box"]
        assert box.attrs["dimension"] == 2
        assert [b.decode() if isinstance(b, bytes) else b for b in box.attrs["boundary"]] \
            == ["periodic", "periodic"]
        assert f["particles/all/box/edges/value"].shape == (11, 2, 2)
        for name in ("position", "velocity", "force"):
            assert f[f"particles/all/{name}/value"].shape == (11, 36, 2)
        for name in ("angle", "angular_velocity", "torque"):
            assert f[f"particles/all/{name}/value"].shape == (11, 36)
        assert f["particles/all/position/value"].compression == "lzf"
        assert f["particles/all/radius"].shape == (36,)
        assert list(f["particles/all/angle/step"][:]) == list(range(0, 201, 20))
        assert f["observables/stress/value"].shape == (11, 2, 2)
        par = json.loads(f["parameters"].attrs["chiralgran"])
        assert par["drive"]["type"] == "oscillatory"
        # every calculator parameter, the string-valued frame of the drag included
        assert par["calculator"] == dict(dyn.calc.parameters)
        assert par["calculator"]["rotational_drag"] == "flow"
    frames = read_h5md(path)
    assert len(frames) == 11
    last = frames[-1]
    assert last.info["step"] == 200 and last.info["time"] == pytest.approx(10.0)
    assert np.array_equal(last.positions, dyn.atoms.positions)
    assert np.array_equal(last.get_velocities(), dyn.atoms.get_velocities())
    for key in ("radii", "angles", "angular_velocities"):
        assert np.array_equal(last.arrays[key], dyn.atoms.arrays[key])
    assert np.array_equal(last.get_forces(), dyn.atoms.get_forces())
    assert np.array_equal(last.cell.array, dyn.atoms.cell.array)
    assert read_h5md(path, -1).info["step"] == 200
    assert [a.info["step"] for a in read_h5md(path, "::5")] == [0, 100, 200]
    with H5MDReader(path) as r:
        c = r.contacts(-1)
        ref = dyn.contacts()                # the closed contacts of the last state
        for name in ("i", "j", "s", "state", "fn", "ft"):
            assert np.array_equal(c[name], getattr(ref, name)), name
        assert len(c["i"]) > 0 and np.all(np.abs(c["fn"]) > 0)
        # every frame has its forces, the first included (they are the state's)
        assert all(np.all(np.isfinite(r.contacts(k)["fn"])) for k in range(len(r)))
        # two code paths: at frame 0 the particle forces (calculator, full-step velocities,
        # no substrate drag) are the sums of the stored pair forces fn n + ft t on i, -on j
        c0, f0 = r.contacts(0), frames[0]
        cell = cg.Cell(f0.cell.array[:2, :2], (True, True))
        rij = cell.minimum_image(f0.positions[c0["i"], :2] - f0.positions[c0["j"], :2])
        n = rij / np.linalg.norm(rij, axis=1)[:, None]
        fij = c0["fn"][:, None] * n + c0["ft"][:, None] * np.column_stack([-n[:, 1], n[:, 0]])
        total = np.zeros((len(f0), 2))
        np.add.at(total, c0["i"], fij)
        np.add.at(total, c0["j"], -fij)
        assert len(c0["i"]) > 0
        assert np.allclose(total, f0.get_forces()[:, :2], rtol=0, atol=1e-12)


def test_h5md_append_and_resume_truncation(tmp_path):
    dyn = make()
    path = tmp_path / "run.h5"
    w = H5MDWriter(path, dyn.atoms, dyn=dyn)
    dyn.attach(w, interval=10)
    dyn.run(30)
    ck = dyn.checkpoint(tmp_path / "c.ckpt")
    dyn.run(25)                      # frames 40, 50 were written after the checkpoint
    w.close()
    assert read_h5md(path, -1).info["step"] == 50
    back = cg.DrivenDynamics.from_checkpoint(ck)
    w2 = H5MDWriter(path, back.atoms, dyn=back, mode="a")
    assert list(w2._step[:]) == [0, 10, 20, 30]          # frames after the checkpoint dropped
    back.attach(w2, interval=10)
    back.run(25)
    w2.close()
    with H5MDReader(path) as r:
        assert list(r.steps) == [0, 10, 20, 30, 40, 50]
    with pytest.raises(ValueError, match="holds 36 particles"):
        H5MDWriter(path, cg.build.triangular_lattice(4, 4, 0.9), mode="a")


def test_h5md_append_repairs_a_file_with_separate_clocks(tmp_path):
    """chiralgran <= 0.1.0 recovered a killed writer's file group by group, which gave the
    observables and contacts their own copies of step/time that then stopped growing: an
    appending writer makes them the shared datasets again, and the reader's steps match."""
    from h5compare import assert_shared_clock
    dyn = make()
    path = tmp_path / "run.h5"
    w = H5MDWriter(path, dyn.atoms, dyn=dyn, contacts=True)
    dyn.attach(w, interval=10)
    dyn.run(30)
    w.close()
    dyn.observers.clear()
    with h5py.File(path, "a") as f:                  # what the old recovery produced
        for g in ("observables/strain", "chiralgran/contacts", "particles/all/angle"):
            for name in ("step", "time"):
                data = f[g][name][()]
                del f[g][name]
                f[g].create_dataset(name, data=data, maxshape=(None,), chunks=(1024,))
    with pytest.raises(AssertionError, match="is not the shared"):
        assert_shared_clock(path)
    w = H5MDWriter(path, dyn.atoms, dyn=dyn, mode="a", contacts=True)
    dyn.attach(w, interval=10)
    dyn.run(20)
    w.close()
    assert len(assert_shared_clock(path)) == 2 * (6 + 1 + 4 + 1)
    with H5MDReader(path) as r:
        steps, _, value = r.observable("strain")
        assert list(steps) == list(r.steps) == [0, 10, 20, 30, 40, 50] and len(value) == 6


def test_h5md_frames_survive_sigkill(tmp_path):
    script = tmp_path / "child.py"
    script.write_text(textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from test_data_io import make
        from chiralgran.h5md import H5MDWriter
        dyn = make()
        dyn.attach(H5MDWriter(sys.argv[1], dyn.atoms, dyn=dyn, contacts=True), interval=7)
        dyn.attach(lambda: dyn.nsteps == 60 and os.kill(os.getpid(), signal.SIGKILL),
                   interval=1)
        dyn.run(1000)
    """))
    path = tmp_path / "k.h5"
    proc = subprocess.run([sys.executable, str(script), str(path)], capture_output=True,
                          timeout=60, check=False)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    frames = read_h5md(path)
    assert [f.info["step"] for f in frames] == list(range(0, 57, 7))
    assert all(np.all(np.isfinite(f.positions)) for f in frames)


# ---------------------------------------------------------------------- extxyz
def test_extxyz_roundtrip(tmp_path):
    import ase.io
    dyn = make()
    dyn.run(50)
    frames = [dyn.atoms.copy()]
    frames[0].calc = None
    dyn.run(10)
    write_extxyz(tmp_path / "a.extxyz", [frames[0], dyn.atoms])
    back = ase.io.read(tmp_path / "a.extxyz", ":")
    assert len(back) == 2
    b = back[-1]
    # full precision: every double comes back bit for bit
    for key in ("radii", "angles", "angular_velocities", "torques"):
        ref = dyn.atoms.arrays.get(key, dyn.atoms.calc.results.get(key))
        assert np.array_equal(b.arrays[key], ref), key
    assert np.array_equal(b.arrays["Radius"], dyn.atoms.arrays["radii"])
    assert np.array_equal(b.arrays["Spin"], dyn.atoms.arrays["angular_velocities"])
    assert np.array_equal(b.positions, dyn.atoms.positions)
    assert np.array_equal(b.get_momenta(), dyn.atoms.get_momenta())
    assert np.array_equal(b.get_forces(), dyn.atoms.get_forces())
    assert np.array_equal(b.cell.array, dyn.atoms.cell.array)
    assert list(b.pbc) == [True, True, False]
    # tiny and huge values are kept (8 decimals made a force of 3e-15 zero)
    tiny = dyn.atoms.copy()
    tiny.arrays["angular_velocities"][:3] = [3e-15, -1.2345678901234567e-300, 1e300]
    write_extxyz(tmp_path / "t.extxyz", tiny)
    assert np.array_equal(ase.io.read(tmp_path / "t.extxyz").arrays["angular_velocities"],
                          tiny.arrays["angular_velocities"])
    assert "Radius" in (tmp_path / "a.extxyz").read_text().splitlines()[1]


def test_extxyz_export_is_atomic(tmp_path, monkeypatch):
    """While an export is being written the target keeps its previous content (a reader
    never sees a partial frame), and a failed export leaves it and no temporary behind."""
    import builtins
    dyn = make()
    frames = [dyn.atoms.copy() for _ in range(3)]
    path = tmp_path / "run.extxyz"
    path.write_text("previous export\n")
    seen = []
    real_open = builtins.open

    def spying_open(file, mode="r", *a, **kw):
        fh = real_open(file, mode, *a, **kw)
        if "w" in mode and os.fspath(file) != os.fspath(path):
            seen.append(path.read_text())          # what a reader sees during the write
        return fh
    monkeypatch.setattr(builtins, "open", spying_open)
    write_extxyz(path, frames)
    monkeypatch.undo()
    assert seen and all(t == "previous export\n" for t in seen)
    assert len(__import__("ase.io").io.read(path, ":")) == 3
    good = path.read_bytes()

    import ase.io.extxyz
    real, calls = ase.io.extxyz.output_column_format, []

    def second_frame_fails(*a, **kw):              # Ctrl-C after the first frame
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return real(*a, **kw)
    monkeypatch.setattr(ase.io.extxyz, "output_column_format", second_frame_fails)
    with pytest.raises(KeyboardInterrupt):
        write_extxyz(path, frames)
    monkeypatch.undo()
    assert path.read_bytes() == good
    assert sorted(os.listdir(tmp_path)) == ["run.extxyz"]


# ---------------------------------------------------------------------- viewer
def recorded_frames(tmp_path, steps, interval=20):
    """Frames of a short run of :func:`make` written to and read back from H5MD."""
    dyn = make()
    w = H5MDWriter(tmp_path / "v.h5", dyn.atoms, dyn=dyn)
    dyn.attach(w, interval=interval)
    dyn.run(steps)
    w.close()
    return read_h5md(tmp_path / "v.h5")


def test_view_png_and_gif(tmp_path):
    from chiralgran.view import quantity, save_animation, save_png
    assert cg.view.save_png is save_png and cg.gsd.read_gsd     # importable from the package
    frames = recorded_frames(tmp_path, 60)
    d = quantity(frames[2], "dangle", frames[1])
    assert np.allclose(d, (frames[2].arrays["angles"] - frames[1].arrays["angles"]) / 1.0)
    assert np.allclose(quantity(frames[2], "force"),
                       np.linalg.norm(frames[2].get_forces(), axis=1))
    with pytest.raises(ValueError, match="did you mean 'spin'"):
        quantity(frames[0], "spn")
    save_png(frames, tmp_path / "a.png", frame=-1, color="dangle")
    save_animation(frames, tmp_path / "a.gif", color="angle")
    assert (tmp_path / "a.png").stat().st_size > 1000
    from PIL import Image
    assert Image.open(tmp_path / "a.gif").n_frames == len(frames)


def test_view_reads_only_the_frames_it_draws(tmp_path, capsys, monkeypatch):
    """`chiralgran view` of one frame of a 31-frame file reads that frame (and, for
    dangle, its predecessor); an animation of ::10 reads those 4; a GIF shows a progress
    bar of the frames encoded on a terminal."""
    from chiralgran.view import save_animation
    recorded_frames(tmp_path, 600)
    read = []
    real = H5MDReader._frame
    monkeypatch.setattr(H5MDReader, "_frame", lambda self, k: read.append(k) or real(self, k))
    h5 = str(tmp_path / "v.h5")
    assert cli_data.main(["view", h5, "--frame", "7", "-o", str(tmp_path / "a.png"), "-q"]) == 0
    assert read == [7]
    read.clear()
    assert cli_data.main(["view", h5, "--color", "dangle", "-o", str(tmp_path / "b.png"),
                          "-q"]) == 0
    assert sorted(read) == [29, 30]
    read.clear()
    assert cli_data.main(["view", h5, "--gif", str(tmp_path / "a.gif"), "--frames", "::10",
                          "-q"]) == 0
    assert read == [0, 10, 20, 30]
    capsys.readouterr()
    frames = read_h5md(h5, "::10")
    save_animation(frames, tmp_path / "c.gif", progress=True)
    err = capsys.readouterr().err
    assert "c.gif" in err and "4/4" in err and "frame" in err


def test_dangle_without_a_previous_frame_says_what_it_draws(tmp_path):
    """The first frame has no angle change: it is drawn as the spin and its title and
    colour bar say so; later frames are the angle change."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from chiralgran.view import render
    frames = recorded_frames(tmp_path, 40)
    fig, ax = plt.subplots()
    _, coll = render(frames[0], color="dangle", ax=ax)
    assert "no previous frame" in ax.get_title()
    assert "no previous frame" in fig.axes[-1].get_ylabel()
    assert np.array_equal(coll.get_array()[:len(frames[0])],
                          frames[0].arrays["angular_velocities"])
    fig2, ax2 = plt.subplots()
    _, coll2 = render(frames[1], color="dangle", prev=frames[0], ax=ax2)
    assert "no previous frame" not in ax2.get_title()
    assert fig2.axes[-1].get_ylabel() == "angle change / time between frames"
    dth = (frames[1].arrays["angles"] - frames[0].arrays["angles"]) / 1.0
    assert np.allclose(coll2.get_array()[:len(frames[1])], dth)
    plt.close("all")


def test_info_shows_point_loads_and_the_example_scene_runs(tmp_path, capsys, monkeypatch):
    """The shipped example scene (`chiralgran demo --write-scene`) runs; point loads
    given in a scene are recorded in the trajectory's parameters and the checkpoint,
    and `chiralgran info` prints them."""
    from chiralgran import cli
    monkeypatch.chdir(tmp_path)
    assert cli.main(["demo", "--write-scene", "-q"]) == 0
    assert cli.main(["demo", "--write-scene", "-q"]) == 2           # exists
    capsys.readouterr()
    text = (tmp_path / "scene.toml").read_text()
    assert text == cli.example_scene() and load_scene("scene.toml")["model"]["eps"] == 0.6
    (tmp_path / "scene.toml").write_text(text + "\n[[loads]]\nindices = [3, 17]\n"
                                         "force = [0.001, 0.0]\ntorque = 0.0005\n")
    assert cli.main(["run", "scene.toml", "--steps", "200", "-q"]) == 0
    want = [{"indices": [3, 17], "force": [[0.001, 0.0]] * 2, "torque": [0.0005] * 2}]
    for f in ("run.h5", "run.ckpt"):
        assert cli.main(["info", f, "--json"]) == 0
        d = json.loads(capsys.readouterr().out)
        got = d["parameters"]["loads"] if f == "run.h5" else d["loads"]
        assert got == want, f
    assert cli.main(["info", "run.h5"]) == 0
    assert ("loads: [indices=[3, 17], force=[[0.001, 0], [0.001, 0]], torque=[0.0005, 0.0005]]"
            in capsys.readouterr().out)


def test_view_mp4(tmp_path):
    """MP4 through ffmpeg: the imageio-ffmpeg binary of the test extras when ffmpeg is not
    on the PATH; the file decodes to one video frame per trajectory frame, and the global
    matplotlib settings are left alone."""
    import matplotlib
    imageio_ffmpeg = pytest.importorskip(
        "imageio_ffmpeg", reason="the MP4 check decodes with imageio-ffmpeg, a test extra: "
                                 "pip install -e '.[test]'")
    from chiralgran.view import save_animation
    before = matplotlib.rcParams["animation.ffmpeg_path"]
    frames = recorded_frames(tmp_path, 80)
    save_animation(frames, tmp_path / "a.mp4", color="spin", fps=5)
    nframes, secs = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "a.mp4"))
    assert nframes == len(frames) == 5
    assert secs == pytest.approx(len(frames) / 5, rel=0.05)
    assert matplotlib.rcParams["animation.ffmpeg_path"] == before


# ---------------------------------------------------------------------- scenes + CLI
SCENE = scene_text(
    run="dt = {dt}\nsteps = 300\ncheck_timestep = {check}\n",
    output=('h5md = "run.h5"\ninterval = 50\ncontacts = true\ncheckpoint = "run.ckpt"\n'
            "checkpoint_interval = 100\n"))


@pytest.mark.parametrize("text, msg", [
    ('[drive]\namplitud = 1', r"unknown key 'scene.drive.amplitud' \(did you mean 'amplitude'\?\)"),
    ('[lattic]\nnx = 2', r"unknown section 'scene.lattic' \(did you mean 'lattice'\?\)"),
    ('[lattice]\nnx = 4\nny = 4', r"missing key 'scene.lattice.phi'"),
    ('[lattice]\nnx = "4"\nny = 4\nphi = 0.9', r"scene.lattice.nx must be an integer"),
    ('[drive]\ntype = "oscilatory"', r"did you mean 'oscillatory'"),
    ('[drive]\ntype = "steady"\namplitude = 0.1', (r"'scene.drive.amplitude' does not apply "
                                                  r"to drive type 'steady'.*rate")),
    ('[drive]\ntype = "oscillatory"\namplitude = 0.1', r"missing key 'scene.drive.period'"),
    ('[run]\ndt = 0.01\nsteps = -1', r"scene.run.steps must be >= 0"),
    ('[model]\nrotational_drag = "fluid"',
     r"scene.model.rotational_drag must be 'flow' .* or 'lab'"),
    ('[[loads]]\nforce = [1.0, 0.0]', r"missing key 'scene.loads\[0\].indices'"),
    ('[[loads]]\nindices = [0]\nforse = [1.0, 0.0]',
     r"unknown key 'scene.loads\[0\].forse' \(did you mean 'force'\?\)"),
    ('[[loads]]\nindices = [0]\nforce = [1.0]', r"scene.loads\[0\].force must be \[fx, fy\]"),
    ('[[loads]]\nindices = []', r"indices must be a non-empty list of integers"),
])
def test_scene_errors(text, msg):
    import tomllib
    data = tomllib.loads(text)
    base = {"lattice": {"nx": 4, "ny": 4, "phi": 0.9}, "run": {"dt": 0.01, "steps": 1}}
    for k, v in data.items():
        base[k] = v
    with pytest.raises(SceneError, match=msg):
        parse_scene(base)


def test_cli_run_info_resume_view(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.format(dt=0.05, check="true"))
    sc = load_scene(scene)
    assert sc["output"]["h5md"] == str(tmp_path / "run.h5") and sc["model"]["mu"] == 1.0
    assert cli_data.main(["run", str(scene), "--steps", "200", "-q"]) == 0
    assert cli_data.main(["run", str(scene), "-q"]) == 2          # outputs exist
    assert "--overwrite" in capsys.readouterr().err
    assert cli_data.main(["info", str(tmp_path / "run.ckpt"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "checkpoint" and info["step"] == 200 and info["n"] == 36
    assert info["target_steps"] == 200
    assert cli_data.main(["resume", str(tmp_path / "run.ckpt"), "--steps", "100", "-q"]) == 0
    assert cli_data.main(["info", str(tmp_path / "run.h5"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 7 and info["steps"] == [0, 300]
    assert info["time"][1] == pytest.approx(15.0) and info["contacts"]
    assert cli_data.main(["info", str(tmp_path / "run.h5")]) == 0
    assert "frames: 7" in capsys.readouterr().out
    # resumed == uninterrupted
    ref = tmp_path / "ref"
    ref.mkdir()
    (ref / "scene.toml").write_text(SCENE.format(dt=0.05, check="true"))
    assert cli_data.main(["run", str(ref / "scene.toml"), "-q"]) == 0
    a, b = read_h5md(tmp_path / "run.h5", -1), read_h5md(ref / "run.h5", -1)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.arrays["angles"], b.arrays["angles"])
    out = tmp_path / "f.png"
    assert cli_data.main(["view", str(tmp_path / "run.h5"), "--color", "spin", "-o", str(out),
                          "-q"]) == 0
    assert out.stat().st_size > 1000


def test_cli_blow_up(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.format(dt=1.5, check="false").replace("phi = 0.93", "phi = 0.95")
                     .replace("steps = 300", "steps = 5000")
                     .replace("period = 10.0", "period = 15.0"))    # whole steps of dt
    assert cli_data.main(["run", str(scene), "-q"]) == 1
    err = capsys.readouterr().err
    assert "blew up: step" in err and "particles" in err and "last good checkpoint" in err
    info = cli_data.info_dict(tmp_path / "run.ckpt")
    assert info["step"] % 100 == 0
    frames = read_h5md(tmp_path / "run.h5")
    assert all(np.all(np.isfinite(f.positions)) for f in frames)


def test_cli_bad_files(tmp_path, capsys):
    (tmp_path / "x.ckpt").write_bytes(b"PK\x03\x04 garbage")
    assert cli_data.main(["info", str(tmp_path / "x.ckpt")]) == 2
    assert "truncated or corrupt" in capsys.readouterr().err
    assert cli_data.main(["resume", str(tmp_path / "nope.ckpt")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_progress_bar_only_on_a_tty():
    import io

    class TTY(io.StringIO):
        def isatty(self):
            return True
    for file, quiet, shown in ((TTY(), False, True), (TTY(), True, False),
                               (io.StringIO(), False, False)):
        dyn = make()
        bar = cli_data.ProgressBar(dyn, 400, quiet=quiet, file=file)
        dyn.attach(bar, interval=cli_data.ProgressBar.interval_for(400))
        dyn.run(400)
        bar.close()
        assert ("step/s" in file.getvalue()) == shown
        assert bar._done == 400


def test_scene_loads_act_on_the_discs():
    """[[loads]] become PointLoads: a constant force on one disc of a frictionless,
    undriven lattice changes the total momentum by F t exactly."""
    import tomllib

    from chiralgran.scene import build_scene
    data = tomllib.loads("""
[lattice]
nx = 4
ny = 4
phi = 0.92
[model]
mu = 0.0
[run]
dt = 0.01
steps = 100
[[loads]]
indices = [3]
force = [0.002, -0.001]
torque = 0.0
""")
    atoms, dyn = build_scene(parse_scene(data))
    p0 = atoms.get_momenta().sum(0)
    dyn.run(100)
    np.testing.assert_allclose(atoms.get_momenta().sum(0)[:2] - p0[:2], [0.002, -0.001],
                               rtol=1e-9)
    bad = parse_scene(dict(data, loads=[{"indices": [99]}]))
    with pytest.raises(SceneError, match="out of range for 16 discs"):
        build_scene(bad)
