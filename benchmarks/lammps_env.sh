#!/usr/bin/env bash
# Create (if missing) the LAMMPS venv used by benchmarks/lammps_bench.py and,
# if arguments are given, run the benchmark with them:
#
#   bash benchmarks/lammps_env.sh                          # just set up / check
#   bash benchmarks/lammps_env.sh --n 1000 4000 --steps 2000 --json out.json
#
# Venv location: $CHIRALGRAN_LAMMPS_VENV (default: <repo>/.venv-lammps).
# Everything comes from PyPI wheels: lammps (ships liblammps with GRANULAR),
# mpich (ships libmpi.so.12, which liblammps links against) and numpy.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
VENV="${CHIRALGRAN_LAMMPS_VENV:-$REPO/.venv-lammps}"
PY="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import lammps, numpy" >/dev/null 2>&1; then
    echo "[lammps_env] creating $VENV" >&2
    "$PY" -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --upgrade pip
    "$VENV/bin/pip" install --quiet lammps mpich numpy
fi

export CHIRALGRAN_LAMMPS_VENV="$VENV"
export LD_LIBRARY_PATH="$VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export OMP_NUM_THREADS=1

# sanity check: library loads and has the styles the benchmark needs
"$VENV/bin/python" - <<'PYEOF'
from lammps import lammps
lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
need = {"pair": ["granular"], "fix": ["nve/sphere", "enforce2d", "deform"],
        "compute": ["contact/atom", "pair/local"]}
missing = [f"{cat} {s}" for cat, names in need.items() for s in names
           if not lmp.has_style(cat, s)]
if missing:
    raise SystemExit(f"LAMMPS build lacks: {', '.join(missing)}")
print(f"[lammps_env] LAMMPS {lmp.version()} OK (GRANULAR present)", flush=True)
lmp.close()
PYEOF

if [ "$#" -gt 0 ]; then
    exec "$VENV/bin/python" "$HERE/lammps_bench.py" "$@"
fi
