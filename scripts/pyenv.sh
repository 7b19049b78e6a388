#!/usr/bin/env bash
# A private Python in .deps/py for the tests that check our files with the real Python readers:
# numpy (hand_dapg's pickles load in pickle + numpy), minari (its loader reads our Minari
# datasets; its Arrow/Parquet storage needs pyarrow and, imported at load, Pillow) and pyarrow
# (our LeRobot v3.0 datasets; `lerobot` itself pulls torch and CUDA wheels, so it is not
# installed), jsonschema (our Foxglove messages against Foxglove's schemas) and mujoco (MuJoCo's
# own Python binding, the reference env of sim/tests/tasks.rs: the same 3.17.0 as the library
# scripts/deps.sh fetches). Versions are pinned. Idempotent: a complete environment is left alone.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$root/.deps/py"
pins=(numpy==2.2.6 minari==0.5.4 gymnasium==1.4.0 pyarrow==26.0.1 pillow==13.0.0 jsonschema==4.26.0 mujoco==3.17.0)
check='import numpy, minari, pyarrow, PIL, jsonschema, mujoco; assert (numpy.__version__, minari.__version__, pyarrow.__version__, mujoco.__version__) == ("2.2.6", "0.5.4", "26.0.1", "3.17.0")'
if [ -x "$py/bin/python" ] && "$py/bin/python" -c "$check" 2>/dev/null; then
  exit 0
fi
command -v python3 >/dev/null 2>&1 || { echo "pyenv: error: python3 is needed for the pickle and dataset tests" >&2; exit 1; }
if [ ! -x "$py/bin/python" ]; then
  python3 -m venv "$py" || { echo "pyenv: error: python3 -m venv failed (apt-get install python3-venv)" >&2; exit 1; }
fi
"$py/bin/python" -m pip install --quiet --disable-pip-version-check "${pins[@]}" \
  || { echo "pyenv: error: could not install ${pins[*]} from PyPI (no network?)" >&2; rm -rf "$py"; exit 1; }
"$py/bin/python" -c "$check" || { echo "pyenv: error: the installed versions are not the pinned ones" >&2; exit 1; }
echo "pyenv: ${pins[*]} in .deps/py (for the pickle, dataset and reference-env tests)" >&2
