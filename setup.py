"""Build the Cython core of chiralgran.

OpenMP is used when the compiler accepts ``-fopenmp`` (set ``CHIRALGRAN_NO_OPENMP=1``
to build serially).
"""
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup


def _has_openmp():
    if os.environ.get("CHIRALGRAN_NO_OPENMP"):
        return False
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        return False
    src = "#include <omp.h>\nint main(void){return omp_get_max_threads() > 0 ? 0 : 1;}\n"
    with tempfile.TemporaryDirectory() as d:
        f = os.path.join(d, "t.c")
        with open(f, "w") as fh:
            fh.write(src)
        try:
            r = subprocess.run([cc, "-fopenmp", f, "-o", os.path.join(d, "t")],
                               capture_output=True)
        except OSError:
            return False
        return r.returncode == 0


omp = _has_openmp()
cflags = ["-O3", "-ffp-contract=off"]
lflags = []
if omp:
    cflags.append("-fopenmp")
    lflags.append("-fopenmp")
print(f"chiralgran: building with OpenMP = {omp}", file=sys.stderr)

#: the compiled core, one extension per concern (docs/architecture.md), and the compiled
#: kernels of the analysis (paths below chiralgran/)
MODULES = ("_cell", "_nlist", "_forces", "_integrate", "_engine", "analysis/_d2min",
           "analysis/_triangulation")

extensions = [
    Extension(
        f"chiralgran.{name.replace('/', '.')}",
        [f"chiralgran/{name}.pyx"],
        include_dirs=[np.get_include()],
        extra_compile_args=cflags,
        extra_link_args=lflags,
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    )
    for name in MODULES
]

setup(
    ext_modules=cythonize(
        extensions,
        compiler_directives={
            "language_level": 3,
            "boundscheck": False,
            "wraparound": False,
            "cdivision": True,
            "initializedcheck": False,
        },
    ),
)
