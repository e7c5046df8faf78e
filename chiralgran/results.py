"""Output helpers for measurement results: JSON files and the stress-strain figure."""
from __future__ import annotations

import json
import os

import numpy as np

__all__ = ["to_json", "write_json", "plot_stress_strain"]


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def to_json(data, indent=2):
    """JSON text of ``data`` (numpy types converted, NaN -> null)."""
    return json.dumps(_clean(data), indent=indent)


def write_json(data, path):
    """Write ``data`` as JSON (:func:`to_json`) to ``path``, creating its folder.

    Atomic (:func:`chiralgran.runfiles.atomic_output`): an interrupted or failing write
    leaves the previous file as it was, never a truncated one.  Returns ``path``.
    """
    from .runfiles import atomic_output

    text = to_json(data) + "\n"
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with atomic_output(path) as tmp, open(tmp, "w") as fh:
        fh.write(text)
    return path


def plot_stress_strain(results, labels, path, mode=3, components=(2, 3), title=None):
    """Fig. 2b-like plot: response of stress components ``components`` (default shear
    stress 1 and 2) to basis strain ``mode`` (default pure shear 2), one marker style per
    result (:class:`chiralgran.measure.ElasticTensor`), with the fitted slopes.

    Returns the path of the PNG written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .strain import STRAIN_NAMES, STRESS_NAMES

    markers = ("o", "^", "s", "D")
    colors = {2: "C3", 3: "C0", 0: "C2", 1: "C1"}
    fig, axes = plt.subplots(1, len(components), figsize=(4.2 * len(components), 3.6),
                             squeeze=False)
    for ax, comp in zip(axes[0], components):
        for k, (res, lab) in enumerate(zip(results, labels)):
            ser = res.series
            x = np.concatenate([[0.0], ser["strain"]])
            y = np.concatenate([[0.0], ser["dstress"][mode, :, comp]])
            e = np.concatenate([[0.0], ser["dstress_err"][mode, :, comp]])
            c = colors.get(comp, "k") if k == 0 else "0.5"
            ax.errorbar(x, y, yerr=e, fmt=markers[k % 4], color=c, mfc="none" if k else c,
                        label=f"{lab}: slope {res.C[comp, mode]:+.3g}")
            xx = np.linspace(min(x.min(), 0), x.max(), 2)
            ax.plot(xx, res.C[comp, mode] * xx, "-", color=c, lw=0.8)
        ax.set_xlabel(f"strain e{mode} ({STRAIN_NAMES[mode]})")
        ax.set_ylabel(f"Δσ{comp} ({STRESS_NAMES[comp]})")
        ax.ticklabel_format(style="sci", scilimits=(-2, 2))
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
