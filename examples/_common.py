"""Helpers shared by the figure scripts of ``examples/`` (not an example itself).

The scripts import it as ``_common``: Python puts the folder of the script it runs first
on ``sys.path``, so ``python examples/NAME.py`` finds it from any working directory.
"""
import argparse
import os
import time

from chiralgran.results import write_json

#: default output folder of every script, relative to the working folder; the figures of
#: docs/ are written with an explicit ``--out docs/figures/...``
OUT_DIR = "figures"


def default_out(name, ext=".png"):
    """Default output path of a script: ``figures/<name><ext>`` in the folder it
    is run from.

    Parameters
    ----------
    name : str
        File name without extension, e.g. ``"fig3ab_spin"``.
    ext : str
        ``".png"`` (a figure; its JSON goes next to it) or ``".json"``.

    Returns
    -------
    str
        The relative path.
    """
    return os.path.join(OUT_DIR, name + ext)


def figure_parser(doc, out, n, n_help="lattice nx = ny"):
    """Command-line parser with the options every figure script has.

    Parameters
    ----------
    doc : str
        The script's docstring; its first line is the description.
    out : str
        Default of ``--out`` (PNG path; the JSON is written next to it).
    n : int
        Default of ``--n`` (lattice size).
    n_help : str
        Help text of ``--n``.

    Returns
    -------
    argparse.ArgumentParser
        Parser with ``--out`` and ``--n``; the script adds its own options.
    """
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default=out, help="PNG path (JSON written next to it)")
    ap.add_argument("--n", type=int, default=n, help=n_help)
    return ap


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend.

    Returns
    -------
    module
        ``matplotlib.pyplot``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi=120):
    """Lay out ``fig``, write it to ``path`` (creating the folder) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str
        Output file.
    dpi : int
        Resolution.
    """
    import matplotlib.pyplot as plt
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def write_results(out, data, t0):
    """Write ``data`` as JSON next to the figure ``out`` and print what was written.

    Parameters
    ----------
    out : str
        PNG path of the figure; the JSON gets the same name with ``.json``.
    data : dict
        Results (``chiralgran.results.write_json`` converts arrays and numbers).
    t0 : float
        ``time.time()`` at the start of the script, for the wall time printed.
    """
    js = os.path.splitext(out)[0] + ".json"
    os.makedirs(os.path.dirname(os.path.abspath(js)), exist_ok=True)
    write_json(data, js)
    print(f"wrote {out} and {js} ({time.time() - t0:.0f} s)")


def write_data(path, data, t0, lead=""):
    """Write ``data`` (with its wall time ``wall_s``) as JSON to ``path`` and say so.

    Parameters
    ----------
    path : str
        JSON file (its folder is created).
    data : dict
        Results; ``data["wall_s"]`` is set to the seconds since ``t0``.
    t0 : float
        ``time.time()`` at the start of the script.
    lead : str
        Printed before "wrote" (e.g. a blank line).
    """
    data["wall_s"] = time.time() - t0
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_json(data, path)
    print(f"{lead}wrote {path} ({data['wall_s']:.0f} s)")
