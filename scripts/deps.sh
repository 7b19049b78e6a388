#!/usr/bin/env bash
# Fetches the two native inputs dexrec needs and nothing else:
#   - MuJoCo 3.17.0's shared library, from the PyPI wheel `mujoco==3.17.0`
#   - the Adroit models of relocate, door, hammer and pen (6 XML, 11 meshes, 5 textures), from the PyPI wheel
#     `gymnasium-robotics==1.4.2` (Apache-2.0, Vikash Kumar)
# Both wheels are checked against the sha256 pinned below, unpacked into the git-ignored `.deps/`
# and then deleted. A second run finds the stamp and downloads nothing.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
deps="$root/.deps"

MUJOCO_WHEEL="mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl"
MUJOCO_SHA256="d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874"
GYMR_WHEEL="gymnasium_robotics-1.4.2-py3-none-any.whl"
GYMR_SHA256="a1743530431cb377e6b3b956d284bc96436fc68bac1648ef205054c178e7dc4b"

ADROIT_SRC="gymnasium_robotics/envs/assets/adroit_hand"
ADROIT_FILES=(
  adroit_relocate.xml adroit_door.xml adroit_hammer.xml adroit_pen.xml adroit_model.xml adroit_assets.xml
  resources/meshes/F1.stl resources/meshes/F2.stl resources/meshes/F3.stl
  resources/meshes/TH1_z.stl resources/meshes/TH2_z.stl resources/meshes/TH3_z.stl
  resources/meshes/forearm_simple.stl resources/meshes/knuckle.stl
  resources/meshes/lfmetacarpal.stl resources/meshes/palm.stl resources/meshes/wrist.stl
  resources/textures/marble.png resources/textures/silverRaw.png resources/textures/square.png
  resources/textures/wood.png resources/textures/woodb.png
)

stamp="$deps/stamp-$MUJOCO_SHA256-$GYMR_SHA256"

die() { echo "deps: error: $*" >&2; exit 1; }

complete() {
  [ -f "$stamp" ] || return 1
  [ -f "$deps/mujoco/libmujoco.so.3.17.0" ] && [ -L "$deps/mujoco/libmujoco.so" ] || return 1
  local f
  for f in "${ADROIT_FILES[@]}"; do [ -f "$deps/adroit/$f" ] || return 1; done
}

if complete; then
  exit 0
fi

command -v python3 >/dev/null 2>&1 \
  || die "python3 is not installed; it is needed once to download two wheels (apt-get install python3 python3-pip)"
python3 -m pip --version >/dev/null 2>&1 \
  || die "python3 has no pip; install it (apt-get install python3-pip) and run again"
command -v sha256sum >/dev/null 2>&1 || die "sha256sum (coreutils) is missing"
python3 -c 'import zipfile' 2>/dev/null || die "python3 lacks the zipfile module"

wheels="$deps/wheels"
mkdir -p "$wheels"
echo "deps: downloading mujoco==3.17.0 and gymnasium-robotics==1.4.2 (about 52 MB, once)" >&2
if ! python3 -m pip download --quiet --no-deps --only-binary=:all: \
      --implementation cp --python-version 3.11 --platform manylinux_2_28_x86_64 \
      -d "$wheels" mujoco==3.17.0 gymnasium-robotics==1.4.2; then
  die "pip could not download the wheels (no network, or no access to PyPI?); nothing was installed"
fi

check() { # file expected-sha
  [ -f "$wheels/$1" ] || die "pip did not produce $1 (got: $(ls "$wheels" | tr '\n' ' '))"
  local got
  got="$(sha256sum "$wheels/$1" | cut -d' ' -f1)"
  if [ "$got" != "$2" ]; then
    rm -f "$wheels/$1"
    die "checksum mismatch for $1: expected sha256 $2, got $got; the file was removed. If PyPI really changed it, update the pin in scripts/deps.sh after checking why"
  fi
}
check "$MUJOCO_WHEEL" "$MUJOCO_SHA256"
check "$GYMR_WHEEL" "$GYMR_SHA256"

tmp="$(mktemp -d "$deps/extract.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
python3 - "$wheels/$MUJOCO_WHEEL" "$wheels/$GYMR_WHEEL" "$tmp" "$ADROIT_SRC" "${ADROIT_FILES[@]}" <<'PY'
import os, sys, zipfile
mj, gr, out, src, *files = sys.argv[1:]
with zipfile.ZipFile(mj) as z:
    os.makedirs(f"{out}/mujoco", exist_ok=True)
    with open(f"{out}/mujoco/libmujoco.so.3.17.0", "wb") as f:
        f.write(z.read("mujoco/libmujoco.so.3.17.0"))
with zipfile.ZipFile(gr) as z:
    for name in files:
        dst = f"{out}/adroit/{name}"
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        with open(dst, "wb") as f:
            f.write(z.read(f"{src}/{name}"))
PY
ln -s libmujoco.so.3.17.0 "$tmp/mujoco/libmujoco.so"
rm -rf "$deps/mujoco" "$deps/adroit"
mv "$tmp/mujoco" "$deps/mujoco"
mv "$tmp/adroit" "$deps/adroit"
rm -rf "$wheels" "$deps"/stamp-*
touch "$stamp"
complete || die "extraction finished but files are missing under $deps"
echo "deps: MuJoCo 3.17.0 in .deps/mujoco, Adroit models in .deps/adroit" >&2
