#!/usr/bin/env bash
# FASTSim 3.1.0 against fueltwin, side by side on this machine, in one run: UDDS, HWFET and US06
# resampled to 10 Hz, FASTSim's 2012_Ford_Fusion.yaml against fueltwin's Fusion over the same
# traces; prints steps per second both ways, their ratio, and fuel economy both ways.
#
#   scripts/bench_fastsim.sh            # work folder /tmp/fueltwin-bench (BENCH_DIR to change)
#
# Creates a virtualenv in the work folder and installs fastsim==3.1.0 from PyPI into it (a
# manylinux wheel for CPython 3.8+ on x86_64); builds the small timing helper in
# scripts/bench_fastsim/ (release, CARGO_TARGET_DIR or the work folder). Not part of the tests.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${BENCH_DIR:-/tmp/fueltwin-bench}"
PYTHON="${PYTHON:-python3}"
TARGET="${CARGO_TARGET_DIR:-$WORK/target}"
CYCLES="${CYCLES:-$ROOT/../shared/data/cycles}"
mkdir -p "$WORK"

echo "== virtualenv $WORK/venv with fastsim==3.1.0"
if [ ! -x "$WORK/venv/bin/python" ]; then
    "$PYTHON" -m venv "$WORK/venv"
fi
"$WORK/venv/bin/python" -m pip install --quiet --disable-pip-version-check "fastsim==3.1.0"
"$WORK/venv/bin/python" -c "import fastsim; print('fastsim', fastsim.__version__)"

echo "== timing helper (release build)"
rm -rf "$WORK/helper"
mkdir -p "$WORK/helper"
cp -r "$ROOT/scripts/bench_fastsim/src" "$WORK/helper/src"
sed "s|path = \"../..\"|path = \"$ROOT\"|" "$ROOT/scripts/bench_fastsim/Cargo.toml" >"$WORK/helper/Cargo.toml"
cp "$ROOT/Cargo.lock" "$WORK/helper/Cargo.lock"
CARGO_TARGET_DIR="$TARGET" cargo build --quiet --release --manifest-path "$WORK/helper/Cargo.toml"

echo "== benchmark"
"$WORK/venv/bin/python" "$ROOT/scripts/bench_fastsim.py" \
    --cycles "$CYCLES" \
    --work "$WORK" \
    --helper "$TARGET/release/bench-fastsim-helper" \
    --vehicle ford-fusion-2011 \
    --json "$WORK/bench.json"
echo "(summary in $WORK/bench.json)"
