#!/usr/bin/env bash
# Installs a dexrec binary and MuJoCo's shared library under a prefix:
#   PREFIX/bin/dexrec, PREFIX/lib/libmujoco.so.3.17.0 and its libmujoco.so link.
# The binary looks for the library beside itself and in ../lib ($ORIGIN rpaths), and carries the
# control page and the default recording, so the prefix works on its own, anywhere.
#   scripts/install.sh PREFIX [BINARY]     (BINARY: target/release/dexrec)
# `make install PREFIX=DIR` builds the release binary and runs this.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
die() { echo "install: error: $*" >&2; exit 1; }

[ $# -ge 1 ] && [ -n "$1" ] || die "usage: scripts/install.sh PREFIX [BINARY]"
prefix="$1"
bin="${2:-$root/target/release/dexrec}"
lib="$root/.deps/mujoco/libmujoco.so.3.17.0"

[ -x "$bin" ] || die "$bin is not built: run \`make build\` (or give the binary as the second argument)"
[ -f "$lib" ] || die "$lib is missing: run \`make deps\`"

mkdir -p "$prefix/bin" "$prefix/lib"
install -m 0755 "$bin" "$prefix/bin/dexrec.new"
mv -f "$prefix/bin/dexrec.new" "$prefix/bin/dexrec"
install -m 0644 "$lib" "$prefix/lib/libmujoco.so.3.17.0"
ln -sfn libmujoco.so.3.17.0 "$prefix/lib/libmujoco.so"
echo "install: $prefix/bin/dexrec and $prefix/lib/libmujoco.so.3.17.0" >&2
