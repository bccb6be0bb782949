#!/usr/bin/env bash
# A manylinux2014 x86_64 abi3 wheel of crashmc (the release profile) and its sdist, built on
# this machine, written to OUTDIR:
#
#   bash tools/wheel.sh OUTDIR
#
# maturin links the extension against glibc 2.17 through zig (the ziglang package), so the
# wheel installs without Rust on any x86-64 Linux with glibc 2.17 or newer; the code is built
# for the x86-64 baseline and picks AVX2 or AVX-512 at run time (CRASHMC_ISA overrides it).
# auditwheel checks the tag and the libraries the extension links, and prints its report.
set -euo pipefail
out=${1:?usage: bash tools/wheel.sh OUTDIR}
cd "$(dirname "$0")/.."
mkdir -p "$out"
out=$(cd "$out" && pwd)
# the build tools, pinned: maturin's zig support is tested against these
python -m pip install -q "maturin==1.16.0" "ziglang==0.13.0" "auditwheel==6.8.2"
python -m maturin build --release --zig --compatibility manylinux2014 --target x86_64-unknown-linux-gnu --out "$out"
python -m maturin sdist --out "$out"
shopt -s nullglob
wheels=("$out"/crashmc-*manylinux*.whl)
[ ${#wheels[@]} -eq 1 ] || { echo "expected one manylinux wheel in $out, found ${#wheels[@]}" >&2; exit 1; }
python -m auditwheel show "${wheels[0]}"
echo "wheel: ${wheels[0]}"
echo "sdist: $(ls "$out"/crashmc-*.tar.gz)"
