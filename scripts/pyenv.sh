#!/usr/bin/env bash
# A private Python with numpy (pinned) in .deps/py, used only by tests that check our DAPG pickles
# load in Python's pickle + numpy exactly as hand_dapg loads them. Idempotent.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$root/.deps/py"
if [ -x "$py/bin/python" ] && "$py/bin/python" -c 'import numpy' 2>/dev/null; then
  exit 0
fi
command -v python3 >/dev/null 2>&1 || { echo "pyenv: error: python3 is needed for the pickle tests" >&2; exit 1; }
rm -rf "$py"
python3 -m venv "$py" || { echo "pyenv: error: python3 -m venv failed (apt-get install python3-venv)" >&2; exit 1; }
"$py/bin/python" -m pip install --quiet --disable-pip-version-check numpy==2.2.6 \
  || { echo "pyenv: error: could not install numpy==2.2.6 from PyPI (no network?)" >&2; rm -rf "$py"; exit 1; }
echo "pyenv: numpy 2.2.6 in .deps/py (for the pickle tests)" >&2
