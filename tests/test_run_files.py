"""The files of a CLI run: outputs resolve inside the checkpoint's folder (a copied run
resumes into the copy, a checkpoint cannot steer writes elsewhere), one writer per run (an
OS lock naming the holder), stale temporaries cleaned, one overwrite policy validated
before the first byte, SIGKILL/SIGINT + resume equal to the uninterrupted run."""
import importlib.util
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from h5compare import assert_same_gsd, assert_same_h5, snapshot
from scenes import scene_text

from chiralgran import cli
from chiralgran.checkpoint import load_checkpoint
from chiralgran.h5md import H5MDReader

SCENE = scene_text(
    model="nthreads = 1\n", run="dt = 0.05\nsteps = {steps}\n",
    output=('h5md = "{h5md}"\ninterval = {interval}\ncontacts = true\ncheckpoint = "{ckpt}"\n'
            "checkpoint_interval = {every}\n"))

ENV = dict(os.environ, CHIRALGRAN_NUM_THREADS="1", OMP_NUM_THREADS="1")


def scene(folder, steps=300, h5md="run.h5", ckpt="run.ckpt", interval=50, every=100,
          extra=""):
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "scene.toml")
    with open(path, "w") as fh:
        fh.write(SCENE.format(steps=steps, h5md=h5md, ckpt=ckpt, interval=interval,
                              every=every) + extra)
    return path


def run_cli(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def steps_of(h5):
    with H5MDReader(h5) as r:
        return [int(s) for s in r.steps]


def rewrite_extra(path, **output):
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta"]).decode())
    meta["extra"]["output"].update(output)
    data["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **data)


# ---------------------------------------------------------------------- 1. folder copies
def test_resume_of_a_copied_run_writes_into_the_copy(tmp_path, capsys, monkeypatch):
    a, b = tmp_path / "A", tmp_path / "B"
    scene(a)
    monkeypatch.chdir(a)
    assert run_cli(capsys, "run", "scene.toml", "--steps", "200", "-q")[0] == 0
    shutil.copytree(a, b)
    before = snapshot(a)
    monkeypatch.chdir(b)
    assert run_cli(capsys, "resume", "run.ckpt", "--steps", "100", "-q")[0] == 0
    assert snapshot(a) == before                       # the original is not touched
    assert steps_of(b / "run.h5") == list(range(0, 301, 50))
    assert load_checkpoint(b / "run.ckpt")[0]["dynamics"]["nsteps"] == 300
    # with the original gone the copy still resumes (no path into A is needed)
    shutil.rmtree(a)
    assert run_cli(capsys, "resume", str(b / "run.ckpt"), "--steps", "100", "-q")[0] == 0
    assert steps_of(b / "run.h5")[-1] == 400
    meta = load_checkpoint(b / "run.ckpt")[0]
    assert not any(os.path.isabs(str(v)) for v in meta["extra"]["output"].values())
    assert not os.path.isabs(meta["extra"]["scene"])


def test_checkpoint_cannot_steer_writes_outside_its_folder(tmp_path, capsys):
    run = tmp_path / "run"
    victim = tmp_path / "victim" / "notes.txt"
    victim.parent.mkdir()
    victim.write_text("my notes\n")
    assert run_cli(capsys, "run", scene(run), "--steps", "100", "-q")[0] == 0
    ckpt = run / "run.ckpt"
    # a stored checkpoint path is ignored: the checkpoint resumed is the one rewritten
    rewrite_extra(ckpt, checkpoint=str(victim))
    assert run_cli(capsys, "resume", ckpt, "--steps", "50", "-q")[0] == 0
    assert victim.read_text() == "my notes\n"
    assert load_checkpoint(ckpt)[0]["dynamics"]["nsteps"] == 150
    # outputs outside the folder are refused before anything is written
    for bad in (str(victim), "../victim/notes.txt"):
        rewrite_extra(ckpt, h5md=bad)
        before = snapshot(tmp_path)
        code, _, err = run_cli(capsys, "resume", ckpt, "--steps", "50", "-q")
        assert code == 2 and "outside" in err and err.count("\n") == 1, err
        assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------- 2. one writer
def _start_run(folder, steps, every=1000):
    path = scene(folder, steps=steps, interval=1000, every=every)
    proc = subprocess.Popen([sys.executable, "-m", "chiralgran", "run", path, "-q"],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 30
    while not (folder / "run.ckpt").exists() and time.time() < deadline:
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode())
        time.sleep(0.02)
    assert (folder / "run.ckpt").exists()
    return proc


def test_second_writer_is_refused_and_the_lock_dies_with_the_holder(tmp_path, capsys):
    proc = _start_run(tmp_path, 10**9)
    try:
        code, _, err = run_cli(capsys, "resume", tmp_path / "run.ckpt", "--steps", "50", "-q")
        assert code == 2 and f"process {proc.pid}" in err and err.count("\n") == 1, err
        code, _, err = run_cli(capsys, "run", tmp_path / "scene.toml", "--overwrite", "-q")
        assert code == 2 and f"process {proc.pid}" in err, err
        assert proc.poll() is None                     # the holder runs on undisturbed
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    # the kernel released the lock with the killed holder
    assert run_cli(capsys, "resume", tmp_path / "run.ckpt", "--steps", "50", "-q")[0] == 0


# ---------------------------------------------------------------------- 4. stale temporaries
def test_stale_temporaries_of_the_run_are_removed_on_start(tmp_path, capsys):
    assert run_cli(capsys, "run", scene(tmp_path), "--steps", "100", "-q")[0] == 0
    stale = [".run.ckpt.k3j_x9.tmp", "run.h5.recover.tmp"]
    foreign = [".other.ckpt.k3j_x9.tmp", "notes.tmp"]
    for name in stale + foreign:
        (tmp_path / name).write_bytes(b"left by a killed writer")
    assert run_cli(capsys, "resume", tmp_path / "run.ckpt", "--steps", "50", "-q")[0] == 0
    assert not any((tmp_path / n).exists() for n in stale)
    assert all((tmp_path / n).exists() for n in foreign)


# ---------------------------------------------------------------------- 6. overwrite policy
def _with_outputs(folder, capsys, **kw):
    path = scene(folder, **kw)
    assert run_cli(capsys, "run", path, "--steps", "100", "-q")[0] == 0
    return path


@pytest.mark.parametrize("case", ["extxyz", "same-path", "steps", "ckpt-folder",
                                  "resume-steps", "view", "moduli"])
def test_one_overwrite_policy_refuses_before_the_first_byte(tmp_path, capsys, monkeypatch,
                                                            case):
    path = _with_outputs(tmp_path, capsys)
    monkeypatch.chdir(tmp_path)
    if case == "extxyz":              # an existing export is refused like run.h5/run.ckpt
        (tmp_path / "run.extxyz").write_text("mine\n")
        os.remove(tmp_path / "run.h5")
        os.remove(tmp_path / "run.ckpt")
        scene(tmp_path, extra='extxyz = "run.extxyz"\n')
        argv = ["run", path]
    elif case == "same-path":         # checkpoint == trajectory, even with --overwrite
        scene(tmp_path, ckpt="run.h5")
        argv = ["run", path, "--overwrite"]
    elif case == "steps":
        argv = ["run", path, "--overwrite", "--steps", "-5"]
    elif case == "ckpt-folder":       # checkpoint in a folder the trajectory is not in
        scene(tmp_path, ckpt="sub/run.ckpt")
        argv = ["run", path, "--overwrite"]
    elif case == "resume-steps":
        argv = ["resume", "run.ckpt", "--steps", "-5"]
    elif case == "view":
        (tmp_path / "run.png").write_bytes(b"my picture")
        argv = ["view", "run.h5"]
    else:
        os.makedirs("moduli_out")
        (tmp_path / "moduli_out" / "moduli.json").write_text("{}")
        argv = ["moduli", "--nx", "4", "--ny", "4"]
    before = snapshot(tmp_path)
    code, _, err = run_cli(capsys, *argv, "-q")
    assert code == 2 and err.count("\n") == 1, err
    assert snapshot(tmp_path) == before
    if case in ("extxyz", "view", "moduli"):
        assert "--overwrite" in err


# ---------------------------------------------------------------------- 3. kill, resume
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_signalled_run_resumes_into_the_uninterrupted_file(tmp_path, capsys, sig):
    """`chiralgran run`, SIGKILL (by the parent, at a random moment: maybe inside a write)
    or Ctrl-C, then `chiralgran resume`: every dataset of the trajectory, frame by frame,
    equals the one of an uninterrupted `chiralgran run` to the same step."""
    seed = random.SystemRandom().randrange(2**32)
    print(f"signal after random.Random({seed}).uniform(0.1, 0.6) s")
    run = tmp_path / "run"
    gsd = 'gsd = "run.gsd"\n' if importlib.util.find_spec("gsd") else ""
    path = scene(run, steps=10**9, interval=100, every=370, extra=gsd)
    proc = subprocess.Popen([sys.executable, "-m", "chiralgran", "run", path, "-q"],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 30
        while not (run / "run.ckpt").exists() and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(random.Random(seed).uniform(0.1, 0.6))
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = err.decode()
    done = load_checkpoint(run / "run.ckpt")[0]["dynamics"]["nsteps"]
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "Traceback" not in err, err
        assert f"interrupted at step {done}" in err and "chiralgran resume" in err, err
        assert err.count("\n") == 1, err
        assert steps_of(run / "run.h5")[-1] == done - done % 100   # files valid, complete
    else:
        assert proc.returncode == -signal.SIGKILL
    more = 1000
    assert run_cli(capsys, "resume", run / "run.ckpt", "--steps", more, "-q")[0] == 0
    ref = tmp_path / "ref"
    assert run_cli(capsys, "run", scene(ref, interval=100, every=370, extra=gsd), "--steps",
                   done + more, "-q")[0] == 0
    names = assert_same_h5(run / "run.h5", ref / "run.h5")
    if gsd:                     # the GSD trajectory written beside it, appended the same way
        assert assert_same_gsd(run / "run.gsd", ref / "run.gsd") == len(steps_of(ref / "run.h5"))
    assert "observables/strain/step" in names and "chiralgran/contacts/ft" in names
    assert steps_of(run / "run.h5")[-1] == done + more - (done + more) % 100
