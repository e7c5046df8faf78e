"""Helpers shared by the data-layer tests (not a test module): compare two H5MD files
dataset by dataset, snapshot a folder."""
import hashlib
import os

import h5py
import numpy as np


def _walk(group, prefix=""):
    """(name, dataset) for every link to a dataset (visititems sees a hard-linked
    dataset once only)."""
    for key in group:
        obj = group[key]
        name = prefix + key
        if isinstance(obj, h5py.Group):
            yield from _walk(obj, name + "/")
        else:
            yield name, obj


def datasets(path):
    """{name: array} of every dataset link in an HDF5 file."""
    with h5py.File(path, "r") as f:
        return {name: ds[()] for name, ds in _walk(f)}


def assert_shared_clock(path):
    """Every ``step``/``time`` dataset is the one of particles/all/position (hard links)."""
    with h5py.File(path, "r") as f:
        ref = {k: f[f"particles/all/position/{k}"] for k in ("step", "time")}
        found = []
        for name, obj in _walk(f):
            base = name.rsplit("/", 1)[-1]
            if base in ref:
                found.append(name)
                assert obj == ref[base], f"{name} is not the shared {base} dataset"
        return found


def assert_same_h5(a, b, skip=()):
    """Files ``a`` and ``b`` hold the same datasets with the same values (NaN == NaN),
    frame by frame; step/time hard links intact in both."""
    da, db = datasets(a), datasets(b)
    names = sorted(set(da) | set(db))
    assert sorted(da) == sorted(db), (sorted(set(da) ^ set(db)))
    for name in names:
        if any(name.startswith(s) for s in skip):
            continue
        x, y = da[name], db[name]
        assert np.shape(x) == np.shape(y), (name, np.shape(x), np.shape(y))
        if np.ndim(x) and x.shape[0]:
            for k in range(x.shape[0]):      # frame by frame: names the first bad frame
                assert np.array_equal(x[k], y[k], equal_nan=x.dtype.kind == "f"), (name, k)
        else:
            assert np.array_equal(x, y, equal_nan=np.asarray(x).dtype.kind == "f"), name
    assert_shared_clock(a)
    assert_shared_clock(b)
    return names


def snapshot(folder):
    """{relative path: sha256} of every file below ``folder``."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            p = os.path.join(root, name)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def gsd_frames(path):
    """Every field of every frame of a GSD file as gsd.hoomd reads it (which chunks a
    frame stores depends on what its writer saw before: GSD omits values equal to frame
    0's, so files are compared by what they read as)."""
    import gsd.hoomd
    out = []
    with gsd.hoomd.open(path) as t:
        for f in t:
            d = {f"configuration/{k}": getattr(f.configuration, k)
                 for k in ("step", "dimensions", "box")}
            d.update({f"particles/{k}": getattr(f.particles, k)
                      for k in f.particles._default_value})
            d.update({f"log/{k}": v for k, v in f.log.items()})
            out.append(d)
    return out


def assert_same_gsd(a, b):
    fa, fb = gsd_frames(a), gsd_frames(b)
    assert len(fa) == len(fb), (len(fa), len(fb))
    for k, (x, y) in enumerate(zip(fa, fb)):
        assert sorted(x) == sorted(y), k
        for name in x:
            assert np.array_equal(np.asarray(x[name]), np.asarray(y[name])), (k, name)
    return len(fa)
