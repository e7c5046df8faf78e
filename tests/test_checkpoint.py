"""Checkpoints: a SIGKILLed run resumed from its last checkpoint is bit-for-bit the
uninterrupted run; broken or incompatible files give clear errors; writes are atomic."""
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from h5compare import assert_same_h5

import chiralgran as cg
from chiralgran.checkpoint import (
    FORMAT_VERSION,
    Checkpointer,
    CheckpointError,
    load_checkpoint,
)
from chiralgran.h5md import H5MDReader, H5MDWriter

BUILD = textwrap.dedent("""
    import numpy as np
    import chiralgran as cg

    def make(kind):
        atoms = cg.build.triangular_lattice(8, 8, 0.93)
        if kind == "boundary":
            atoms.pbc = (True, False, False)
        rng = np.random.default_rng(7)
        v = np.zeros((len(atoms), 3))
        v[:, :2] = rng.normal(0.0, 0.05, (len(atoms), 2))
        atoms.set_velocities(v)
        atoms.arrays["angular_velocities"][:] = rng.normal(0.0, 0.05, len(atoms))
        atoms.calc = cg.ChiralGranular(kt=10.0, zeta_n=0.5, zeta_t=0.3, mu=0.5, eps=0.4,
                                       zeta=0.01, zeta_r=0.01, nthreads=1)
        drive = {"oscillatory": cg.OscillatoryShear(0.08, 10.0),
                 "steady": cg.SteadyShear(0.05),          # box flips within the run
                 "boundary": cg.BoundaryShear(0.08, 10.0)}[kind]
        loads = [cg.PointLoad([3, 17], force=(0.01, -0.005), torque=0.002)]
        return cg.DrivenDynamics(atoms, 0.05, drive=drive, loads=loads,
                                 scheme="verlet-predicted" if kind == "steady" else "verlet")
""")
NS = {}
exec(BUILD, NS)  # noqa: S102 - the same source is the child script below
make = NS["make"]

CHILD = BUILD + textwrap.dedent("""
    import os, signal, sys
    from chiralgran.checkpoint import Checkpointer
    from chiralgran.h5md import H5MDWriter
    kind, ckpt, h5, every, kill_at, total = sys.argv[1:7]
    every, kill_at, total = int(every), int(kill_at), int(total)
    dyn = make(kind)
    dyn.attach(H5MDWriter(h5, dyn.atoms, dyn=dyn, contacts=True), interval=25)
    dyn.attach(Checkpointer(ckpt, dyn), interval=every)
    if kill_at > 0:
        def killer():
            if dyn.nsteps == kill_at:
                os.kill(os.getpid(), signal.SIGKILL)
        dyn.attach(killer, interval=1)
    print("started", flush=True)
    dyn.run(total)
""")

ENV = dict(os.environ, CHIRALGRAN_NUM_THREADS="1", OMP_NUM_THREADS="1")


def _state_equal(a, b):
    sa, sb = a.get_state(), b.get_state()
    assert sa.keys() == sb.keys()
    for k in sa:
        if isinstance(sa[k], np.ndarray):
            assert sa[k].shape == sb[k].shape and np.array_equal(sa[k], sb[k]), k
        else:
            assert sa[k] == sb[k], k
    for key in ("positions", "momenta", "angles", "angular_velocities"):
        assert np.array_equal(a.atoms.arrays[key], b.atoms.arrays[key]), key
    assert np.array_equal(a.atoms.cell.array, b.atoms.cell.array)
    assert a.nsteps == b.nsteps


def _resume_and_compare(tmp_path, kind, ckpt, h5, total, killed_at):
    meta, _ = load_checkpoint(ckpt)
    done = meta["dynamics"]["nsteps"]
    assert 0 <= done <= (killed_at if killed_at is not None else done)
    # the killed run's trajectory is readable up to the kill (and past the checkpoint)
    with H5MDReader(h5) as r:
        assert len(r) >= 1 and r.steps[-1] >= done - done % 25
        if killed_at is not None:
            assert r.steps[-1] <= killed_at
    dyn = cg.DrivenDynamics.from_checkpoint(ckpt)
    assert dyn.nsteps == done
    w = H5MDWriter(h5, dyn.atoms, dyn=dyn, mode="a", contacts=True)
    dyn.attach(w, interval=25)
    dyn.run(total - done)
    w.close()
    ref = make(kind)
    wref = H5MDWriter(tmp_path / "ref.h5", ref.atoms, dyn=ref, contacts=True)
    ref.attach(wref, interval=25)
    ref.run(total)
    wref.close()
    _state_equal(dyn, ref)
    c = dyn.contacts()
    assert len(c.i) > 0 and np.any(c.s != 0)                # history was exercised
    # the appended trajectory equals the uninterrupted one: every dataset, frame by frame
    # (positions ... contact forces, observables and their step/time, still hard links)
    names = assert_same_h5(h5, tmp_path / "ref.h5")
    assert "chiralgran/contacts/fn" in names and "observables/strain/step" in names


KINDS = ["oscillatory", "steady", "boundary"]
TOTAL, EVERY = 700, 37


@pytest.fixture(scope="module")
def killed_runs(tmp_path_factory):
    """One child per drive, run in parallel, each SIGKILLing itself at a random step."""
    runs, procs = {}, {}
    seed = random.SystemRandom().randrange(2**32)
    print(f"killed_runs: kill steps drawn with random.Random({seed})")   # to reproduce
    rng = random.Random(seed)
    for kind in KINDS:
        d = tmp_path_factory.mktemp(kind)
        kill_at = rng.randint(EVERY + 1, TOTAL - 2)
        if kill_at % EVERY == 0:
            kill_at += 1
        (d / "child.py").write_text(CHILD)
        procs[kind] = subprocess.Popen(
            [sys.executable, str(d / "child.py"), kind, str(d / "run.ckpt"), str(d / "run.h5"),
             str(EVERY), str(kill_at), str(TOTAL)], env=ENV, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE)
        runs[kind] = (d, kill_at)
    out = {}
    for kind, p in procs.items():
        _, err = p.communicate(timeout=60)
        out[kind] = runs[kind] + (p.returncode, err.decode())
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_sigkill_at_random_step_resumes_bit_for_bit(killed_runs, kind):
    d, kill_at, code, err = killed_runs[kind]
    assert code == -signal.SIGKILL, (kill_at, err)
    _resume_and_compare(d, kind, d / "run.ckpt", d / "run.h5", TOTAL, kill_at)


def test_killed_by_parent_mid_run(tmp_path):
    """The parent SIGKILLs the child at an arbitrary moment (possibly during a write)."""
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    ckpt, h5 = tmp_path / "run.ckpt", tmp_path / "run.h5"
    proc = subprocess.Popen([sys.executable, str(script), "oscillatory", str(ckpt), str(h5),
                             "50", "0", "10000000"], env=ENV, stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == b"started"
        deadline = time.time() + 30
        while not ckpt.exists() and time.time() < deadline:
            time.sleep(0.01)
        seed = random.SystemRandom().randrange(2**32)
        print(f"SIGKILL after random.Random({seed}).uniform(0.2, 0.6) s")   # to reproduce
        time.sleep(random.Random(seed).uniform(0.2, 0.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    meta, _ = load_checkpoint(ckpt)          # intact despite the kill
    done = meta["dynamics"]["nsteps"]
    _resume_and_compare(tmp_path, "oscillatory", ckpt, h5, done + 150, None)


def _rewrite_meta(path, **changes):
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta"]).decode())
    meta.update(changes)
    data["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **data)


@pytest.fixture
def ckpt(tmp_path):
    dyn = make("oscillatory")
    dyn.run(20)
    return dyn.checkpoint(tmp_path / "a.ckpt")


@pytest.mark.parametrize("keep", [0.5, 0.99, 0.0])
def test_truncated_checkpoint(ckpt, keep):
    size = os.path.getsize(ckpt)
    with open(ckpt, "r+b") as fh:
        fh.truncate(int(size * keep))
    with pytest.raises(CheckpointError, match="truncated or corrupt.*earlier checkpoint"):
        load_checkpoint(ckpt)
    with pytest.raises(CheckpointError):
        cg.DrivenDynamics.from_checkpoint(ckpt)


def test_corrupted_checkpoint(ckpt):
    raw = bytearray(Path(ckpt).read_bytes())
    mid = len(raw) // 3
    raw[mid:mid + 64] = bytes(64)
    Path(ckpt).write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(ckpt)


def test_incompatible_format_version(ckpt):
    _rewrite_meta(ckpt, format_version=[FORMAT_VERSION[0] + 1, 0])
    with pytest.raises(CheckpointError, match=r"format version 3\.0.*reads formats 1\.x and "
                                              r"2\.x; resume it with the chiralgran version "
                                              r"that wrote it"):
        cg.DrivenDynamics.from_checkpoint(ckpt)


def test_not_a_checkpoint(tmp_path, ckpt):
    _rewrite_meta(ckpt, format="something-else")
    with pytest.raises(CheckpointError, match="not a chiralgran checkpoint"):
        load_checkpoint(ckpt)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.ckpt")


def test_crash_during_write_keeps_previous(tmp_path, monkeypatch):
    dyn = make("oscillatory")
    path = dyn.checkpoint(tmp_path / "a.ckpt")
    before = Path(path).read_bytes()
    dyn.run(10)

    def boom(fh, **arrays):
        fh.write(b"PK partial")
        raise KeyboardInterrupt
    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        dyn.checkpoint(path)
    monkeypatch.undo()
    assert Path(path).read_bytes() == before
    assert os.listdir(tmp_path) == ["a.ckpt"]          # no temporary file left behind
    assert load_checkpoint(path)[0]["dynamics"]["nsteps"] == 0


def test_checkpointer_and_metadata(tmp_path):
    dyn = make("boundary")
    c = Checkpointer(tmp_path / "b.ckpt", dyn, extra={"note": "x"})
    dyn.attach(c, interval=5)
    dyn.run(12)
    assert c.last_step == 10 and c.nwritten == 3
    meta, st = load_checkpoint(c.path)
    assert meta["drive"]["type"] == "boundary" and meta["extra"] == {"note": "x"}
    assert meta["calculator"]["eps"] == 0.4 and meta["loads"][0]["indices"] == [3, 17]
    assert meta["dynamics"]["nsteps"] == 10 and meta["chiralgran_version"] == cg.__version__
    assert st["pos"].shape == (64, 2)


def test_checkpoint_keeps_rotational_drag_frame_and_old_files_mean_lab(tmp_path):
    """The frame of the rotational drag is part of the model: a checkpoint resumes with it,
    and a checkpoint written before the option existed (no key) resumes in the lab frame,
    the only frame of those versions, bit for bit."""
    from chiralgran.checkpoint import load_dynamics, save_checkpoint
    for frame in ("flow", "lab"):
        dyn = make("oscillatory")
        dyn.calc.set(rotational_drag=frame)
        dyn.run(40)
        path = save_checkpoint(tmp_path / f"{frame}.ckpt", dyn)
        back = load_dynamics(path)
        assert back.calc.parameters["rotational_drag"] == frame
        assert bool(back.get_state()["rdrag_flow"]) == (frame == "flow")
        dyn.run(30)
        back.run(30)
        _state_equal(dyn, back)
    # an old file: strip the key from the metadata and the engine state
    with np.load(tmp_path / "lab.ckpt") as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta"]).decode())
    assert meta["format_version"] == [2, 0]
    del meta["calculator"]["rotational_drag"]
    meta["format_version"] = [1, 0]
    data["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    del data["state.rdrag_flow"]
    old = tmp_path / "old.ckpt"
    with open(old, "wb") as fh:
        np.savez(fh, **data)
    back = load_dynamics(old)
    assert back.calc.parameters["rotational_drag"] == "lab"
    assert not back.get_state()["rdrag_flow"]
    ref = load_dynamics(tmp_path / "lab.ckpt")
    back.run(30)
    ref.run(30)
    assert np.array_equal(back.atoms.arrays["angular_velocities"],
                          ref.atoms.arrays["angular_velocities"])
