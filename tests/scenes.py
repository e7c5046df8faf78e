"""The scene file the CLI tests run: 6 x 6 discs at phi = 0.93 under oscillatory shear
(amplitude 0.08, period 10); each test file gives its own [run] and [output] lines."""


def scene_text(run, output, model=""):
    """TOML text of the test scene; ``run``, ``output`` and extra ``model`` lines as given
    (braces are left alone, so the text can be a ``str.format`` template)."""
    return ("\n[lattice]\nnx = 6\nny = 6\nphi = 0.93\n\n"
            "[model]\nkt = 10.0\nzeta_n = 0.5\neps = 0.3\n" + model
            + "\n[drive]\ntype = \"oscillatory\"\namplitude = 0.08\nperiod = 10.0\n\n"
            "[run]\n" + run + "\n[output]\n" + output)
