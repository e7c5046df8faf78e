"""Parameter sweeps (chiralgran.sweep, ``chiralgran sweep``): grids, the same numbers by
every executor and by a direct measurement, resume after SIGKILL of the driver, a killed
worker loses only its point, invalid points are failed rows, malformed sweep files are
refused before anything runs, the store is replaced atomically and has one writer.

Tiny scenes (4x4 lattice, tens of drive periods) keep the whole file under ~40 s.
"""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import chiralgran as cg
from chiralgran import sweep as sw
from chiralgran.cli import main as cli_main

SCENE = {"lattice": {"nx": 4, "ny": 4, "phi": 0.92},
         "model": {"eps": 0.6},
         "drive": {"type": "oscillatory", "amplitude": 1e-3, "period": 1.0},
         "run": {"dt": 0.01}}
SPIN = {"equilibrate": 20, "average": 10}
ELASTIC = {"equilibrate": 20, "relax": 5, "average": 5, "nsteps": 2, "step": 1e-6,
           "modes": [2, 3]}
#: meta columns that describe where and when a point ran (differ between runs)
RUN_META = {"wall_time", "cpu_time", "started", "finished", "pid", "worker", "host", "index"}


def same_columns(a, b, groups=("params", "results")):
    """Assert two tables hold bit-identical columns (NaN == NaN) in the given groups."""
    for g in groups:
        ga, gb = getattr(a, g), getattr(b, g)
        assert list(ga) == list(gb), g
        for k in ga:
            x, y = ga[k], gb[k]
            assert x.dtype == y.dtype, k
            if x.dtype.kind == "f":
                assert np.array_equal(x, y, equal_nan=True), k
            else:
                assert (x == y).all(), k


def write_sweep(path, store, grid, protocol, measure="spin", extra=""):
    """A SWEEP.toml with the 4x4 SCENE inline."""
    lines = ["[sweep]", f'store = "{store}"', f'measure = "{measure}"', extra, ""]
    for sec, d in SCENE.items():
        lines.append(f"[scene.{sec}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in d.items()]
    lines.append("[protocol]")
    lines += [f"{k} = {json.dumps(v)}" for k, v in protocol.items()]
    lines.append("[grid]")
    lines += [f"{k} = {json.dumps(v)}" for k, v in grid.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------- grids
def test_grid_product_and_zip_expansion():
    g = sw.Grid({"model.eps": [0.3, 0.6], "lattice.phi": [0.91, 0.92, 0.93]},
                zip=[{"model.kt": [10.0, 100.0], "protocol.step": [1e-5, 1e-6]}])
    pts = list(g)
    assert len(g) == len(pts) == 12
    assert pts[0] == {"model.eps": 0.3, "lattice.phi": 0.91, "model.kt": 10.0,
                      "protocol.step": 1e-5}
    assert pts[1]["model.kt"] == 100.0 and pts[1]["protocol.step"] == 1e-6   # zip pairs
    assert [p["lattice.phi"] for p in pts[:6:2]] == [0.91, 0.92, 0.93]
    assert [p["model.eps"] for p in pts] == [0.3] * 6 + [0.6] * 6          # first slowest
    assert len({json.dumps(p, sort_keys=True) for p in pts}) == 12
    with pytest.raises(sw.SweepError, match="'model.kt' is in two axes"):
        sw.Grid({"model.kt": [1.0]}, zip=[{"model.kt": [2.0], "model.mu": [1.0]}])
    # a point's id is its resolved parameters: kt = 10 and kt = 10.0 are one point,
    # seeds and measures make different points
    a = sw.Sweep(SCENE, {"model.kt": [10]}, "spin", protocol=SPIN)
    b = sw.Sweep(SCENE, {"model.kt": [10.0]}, "spin", protocol=SPIN)
    c = sw.Sweep(SCENE, {"model.kt": [10.0]}, "spin", protocol=dict(SPIN, average=11))
    assert a.points[0].id == b.points[0].id != c.points[0].id
    assert a.points[0].params["model.eps"] == 0.6          # the base scene is recorded too
    assert a.points[0].params["protocol.nblocks"] == 5     # and the protocol defaults


# ---------------------------------------------------------------------- numbers
def test_sweep_rows_equal_direct_measurements(tmp_path):
    """Same numbers by the sweep (TOML scene and callable scene) as by a direct call of
    the library; eps > 0 spins clockwise; jitter seeds give distinct, reproducible rows."""
    grid = {"model.eps": [0.3, 0.6]}
    rep = sw.run(SCENE, grid, "elastic", tmp_path / "toml.h5", protocol=ELASTIC,
                 executor="serial")
    assert (rep.done, rep.failed, rep.skipped) == (2, 0, 0)
    t = sw.load(tmp_path / "toml.h5")
    for i, eps in enumerate([0.3, 0.6]):
        et = cg.measure.ElasticTensor(**ELASTIC).compute(
            cg.build.lattice_scene(4, 4, phi=0.92, eps=eps))
        assert t["Ko"][i] == et.moduli["Ko"] and t["G"][i] == et.G
        assert t["C_2_3"][i] == et.C[2, 3] and t["C_3_2_err"][i] == et.C_err[3, 2]
        assert t["Omega"][i] == et.Omega < 0                   # clockwise for eps > 0
    assert np.isnan(t["C_0_0"]).all()                          # mode 0 not measured

    from functools import partial
    scene = partial(cg.build.lattice_scene, nx=4, ny=4, phi=0.92)
    sw.run(scene, {"eps": [0.3, 0.6]}, cg.measure.ElasticTensor, tmp_path / "call.h5",
           protocol=ELASTIC, executor="serial")
    same_columns(t, sw.load(tmp_path / "call.h5"), groups=("results",))

    rep = sw.run(SCENE, {"model.eps": [0.6]}, "spin", tmp_path / "seeds.h5", protocol=SPIN,
                 seeds=[0, 1, 2], builder={"jitter": 0.02}, executor="serial")
    t = sw.load(tmp_path / "seeds.h5")
    assert len(set(t["Omega"])) == 3                           # the seed matters
    again = sw.evaluate(sw.Sweep(SCENE, {"model.eps": [0.6]}, "spin", protocol=SPIN,
                                 seeds=[1], builder={"jitter": 0.02}).tasks[0])
    assert again["results"]["Omega"] == t.where(seed=1)["Omega"][0]   # and is reproducible
    agg = sw.aggregate(t, by=["model.eps"], value="Omega")
    assert agg["n"][0] == 3 and agg["mean"][0] == pytest.approx(t["Omega"].mean(), rel=1e-12)


def test_dask_local_cluster_and_default_pool_give_identical_stores(tmp_path):
    distributed = pytest.importorskip("distributed")
    grid = {"model.eps": [0.3, 0.6], "model.kt": [10.0, -1.0]}
    sw.run(SCENE, grid, "elastic", tmp_path / "pool.h5", protocol=ELASTIC, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        rep = sw.run(SCENE, grid, "elastic", tmp_path / "dask.h5", protocol=ELASTIC,
                     executor=client)
    assert (rep.done, rep.failed) == (2, 2)
    a, b = sw.load(tmp_path / "pool.h5"), sw.load(tmp_path / "dask.h5")
    same_columns(a, b)
    for k in set(a.meta) - RUN_META:
        assert (a.meta[k] == b.meta[k]).all(), k
    assert all(w.startswith("tcp://") for w in b["worker"]) and not any(a["worker"])
    assert len(set(a["pid"])) >= 1 and os.getpid() not in set(a["pid"]) | set(b["pid"])


def test_invalid_point_is_a_failed_row_with_the_engine_message(tmp_path):
    with pytest.raises(ValueError) as direct:
        cg.ChiralGranular(kt=-1.0)
    store = tmp_path / "s.h5"
    rep = sw.run(SCENE, {"model.kt": [10.0, -1.0, 100.0]}, "spin", store, protocol=SPIN,
                 executor="serial")
    assert (rep.done, rep.failed) == (2, 1)
    t = sw.load(store)
    bad = t.where({"model.kt": -1.0})
    assert bad["status"][0] == "failed"
    assert str(direct.value) in bad["error"][0]                 # the library's message
    assert np.isnan(bad["Omega"][0])
    assert bad["error"][0].split(":")[0] in bad["traceback"][0]
    assert (t.done["Omega"] < 0).all()
    rep = sw.run(SCENE, {"model.kt": [10.0, -1.0, 100.0]}, "spin", store, protocol=SPIN,
                 executor="serial")
    assert (rep.done, rep.failed, rep.skipped, rep.skipped_failed) == (0, 0, 3, 1)
    rep = sw.run(SCENE, {"model.kt": [10.0, -1.0, 100.0]}, "spin", store, protocol=SPIN,
                 executor="serial", retry_failed=True)
    assert (rep.done, rep.failed, rep.skipped) == (0, 1, 2)
    t2 = sw.load(store)
    assert len(t2) == 3 and list(t2.where({"model.kt": -1.0})["attempts"]) == [2]
    same_columns(t, t2)


# ---------------------------------------------------------------------- crashes
def _cli(*args):
    code = "import sys; from chiralgran.cli import main; sys.exit(main())"
    return [sys.executable, "-c", code, *map(str, args)]


def test_sigkill_of_the_driver_then_resume_runs_every_point_once(tmp_path):
    proto = {"equilibrate": 300, "average": 100}
    grid = {"model.eps": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7], "model.kt": [10.0, 100.0]}
    path = write_sweep(tmp_path / "sweep.toml", "s.h5", grid, proto)
    store = tmp_path / "s.h5"
    proc = subprocess.Popen(_cli("sweep", path, "--workers", "2", "-q"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if store.exists():
            t = sw.load(store)
            if len(t) >= 3:
                break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = sw.load(store)
    assert 3 <= len(before) < 12, "the sweep must be killed midway"
    assert (before["status"] == "done").all()
    # the killed driver's pool workers exit by themselves
    alive = set(before["pid"].tolist())
    t_kill = time.time()
    while alive and time.time() - t_kill < 20:
        for pid in list(alive):
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                alive.discard(pid)
        time.sleep(0.1)
    print(f"pool workers gone {time.time() - t_kill:.1f} s after the driver was killed")
    assert not alive, "the killed driver's pool workers must exit"
    r = subprocess.run(_cli("sweep", path, "--workers", "2", "-q"), capture_output=True,
                       text=True, timeout=180, check=False)
    assert r.returncode == 0, r.stderr
    assert f"{12 - len(before)} done, 0 failed, {len(before)} skipped" in r.stdout
    after = sw.load(store)
    assert len(after) == 12 and len(set(after["point_id"])) == 12
    assert (after["status"] == "done").all() and (after["attempts"] == 1).all()
    for pid_, started in zip(before["point_id"], before["started"]):
        assert after.where(point_id=pid_)["started"][0] == started    # not rerun
    assert not list(tmp_path.glob("s.h5.tmp-*")) and not (tmp_path / "s.h5.lock").exists()
    # resumed rows are the numbers of an uninterrupted run
    sweep, _ = sw.load_sweep(path)
    ref = {t["id"]: sw.evaluate(t)["results"]["Omega"] for t in sweep.tasks[::5]}
    for pid_, om in ref.items():
        assert after.where(point_id=pid_)["Omega"][0] == om


def spin_or_die(dyn, die=False, equilibrate=20, average=10):
    """A measure that SIGKILLs its own worker process when ``die`` (worker crash)."""
    if die:
        os.kill(os.getpid(), signal.SIGKILL)
    sp = cg.measure.EmergentSpin(equilibrate=equilibrate, average=average).compute(
        dyn.atoms, dyn=dyn)
    return {"Omega": sp.mean, "Omega_err": sp.mean_err}


def test_a_killed_worker_loses_only_its_point(tmp_path):
    grid = sw.Grid(zip=[{"model.eps": [0.3, 0.4, 0.5, 0.6],
                         "protocol.die": [False, False, True, False]}])
    sweep = sw.Sweep(SCENE, grid, spin_or_die)
    rep = sw.execute(sweep, tmp_path / "s.h5", workers=2)
    assert (rep.done, rep.failed) == (3, 1)
    t = sw.load(tmp_path / "s.h5")
    assert list(t.failed["model.eps"]) == [0.5]
    assert t.failed["error"][0].startswith("WorkerDied")
    # the points that ran next to it give the numbers of a run without it
    for task in sweep.tasks:
        if not task["protocol"]["die"]:
            row = t.where(point_id=task["id"])
            assert row["Omega"][0] == sw.evaluate(task)["results"]["Omega"]


# ---------------------------------------------------------------------- bad input
MALFORMED = [      # (case, text replaced in a good file, replacement, key named)
    ("unknown grid key", "model.eps = ", "model.kx = ", "grid.model.kx"),
    ("unknown section", "[grid]", "[gird]", "gird"),
    ("unknown sweep key", 'measure = "spin"', 'measure = "spin"\nstor = "x"', "sweep.stor"),
    ("unknown protocol key", "average = 10", "averag = 10", "protocol.averag"),
    ("empty axis", "model.eps = [0.3, 0.6]", "model.eps = []", "grid.model.eps"),
    ("empty grid", "model.eps = [0.3, 0.6]", "", "'grid'"),
    ("wrong type", "model.eps = [0.3, 0.6]", 'model.eps = [0.3, "a"]', "grid.model.eps[1]"),
    ("wrong int type", "model.eps = [0.3, 0.6]", "lattice.nx = [4, 4.5]",
     "grid.lattice.nx[1]"),
    ("wrong seeds type", 'measure = "spin"', 'measure = "spin"\nseeds = "0"', "sweep.seeds"),
    ("zip lengths", "model.eps = [0.3, 0.6]",
     "model.eps = [0.3, 0.6]\n[[zip]]\nmodel.kt = [10.0, 100.0]\nmodel.mu = [1.0]", "zip[0]"),
]


@pytest.mark.parametrize("case,old,new,key", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed_sweep_file_refused_naming_the_key(tmp_path, capsys, case, old, new, key):
    good = write_sweep(tmp_path / "ok.toml", "s.h5", {"model.eps": [0.3, 0.6]}, SPIN)
    sweep, _ = sw.load_sweep(good)                             # the unchanged file is fine
    assert len(sweep) == 2
    text = good.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new))
    assert cli_main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("chiralgran: error:")
    assert key in err
    assert not (tmp_path / "s.h5").exists()                    # nothing ran


@pytest.mark.parametrize("make, msg", [
    (lambda p: p.write_bytes(b"\x89HDF\r\n\x1a\n\x00\xff"),
     r"is not a TOML sweep file: byte \d+ is not UTF-8 text"),
    (lambda p: p.mkdir(), r"is a folder, not a sweep file"),
    (lambda p: None, r"sweep file .* does not exist"),
], ids=["binary", "folder", "missing"])
def test_unreadable_sweep_file_is_one_line_error(tmp_path, capsys, make, msg):
    """Not text, a folder, absent: exit 2 and one line (read as the scene files are)."""
    import re
    path = tmp_path / "SWEEP.toml"
    make(path)
    assert cli_main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("chiralgran: error:")
    assert re.search(msg, err)


# ---------------------------------------------------------------------- the store
def test_store_has_one_writer_and_failed_writes_leave_it_intact(tmp_path, monkeypatch):
    store = tmp_path / "s.h5"
    sw.run(SCENE, {"model.eps": [0.6]}, "spin", store, protocol=SPIN, executor="serial")
    with sw.ResultStore(store), pytest.raises(sw.SweepError, match="in use by another sweep"):
        sw.run(SCENE, {"model.eps": [0.3]}, "spin", store, protocol=SPIN, executor="serial")
    data = store.read_bytes()
    import h5py
    real = h5py.Group.create_dataset
    calls = []

    def failing(self, name, *a, **kw):
        calls.append(name)
        if len(calls) >= 2:                    # after /params, before /results
            raise OSError("disk full (simulated)")
        return real(self, name, *a, **kw)

    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    with pytest.raises(OSError, match="disk full"):
        sw.run(SCENE, {"model.eps": [0.3]}, "spin", store, protocol=SPIN, executor="serial")
    monkeypatch.undo()
    assert store.read_bytes() == data                          # the old store, untouched
    assert not list(tmp_path.glob("s.h5.tmp-*")) and not (tmp_path / "s.h5.lock").exists()
    (tmp_path / "s.h5.tmp-999999").write_bytes(b"half a file")  # a killed writer's copy
    rep = sw.run(SCENE, {"model.eps": [0.3, 0.6]}, "spin", store, protocol=SPIN,
                 executor="serial")
    assert (rep.done, rep.skipped) == (1, 1) and not list(tmp_path.glob("s.h5.tmp-*"))
    (tmp_path / "other.h5").write_bytes(b"not hdf5")
    with pytest.raises(sw.SweepError, match="not a readable HDF5 file"):
        sw.run(SCENE, {"model.eps": [0.3]}, "spin", tmp_path / "other.h5", protocol=SPIN,
               executor="serial")
