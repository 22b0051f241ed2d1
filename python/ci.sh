#!/usr/bin/env bash
# Builds the Python package (python/) into a venv with `pip install ./python` and runs its tests
# (python/tests) against the polypack binary. `.ci/run` calls it after the cargo tests, so the
# binary and most of the Rust build are already in target/ and reused (CARGO_TARGET_DIR).
#
#   python/ci.sh [VENV]      # default venv: target/ci-python
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-$PWD/target/ci-python}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
pip=("$venv/bin/python" -m pip install --quiet --disable-pip-version-check)

[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
# The build backend runs `maturin` from PATH.
export PATH="$venv/bin:$PATH"
"${pip[@]}" maturin pytest matplotlib numpy mcap==1.6.0 mcap-protobuf-support==0.6.0
# The binary the tests compare analyze's JSON with (and run the small probe and failure scenes
# with): whatever release build is there, else one without optional features.
bin="$CARGO_TARGET_DIR/release/polypack"
[ -x "$bin" ] || cargo build --release --bin polypack
# --no-build-isolation: the venv's maturin, no second download per run.
"${pip[@]}" --no-build-isolation --force-reinstall --no-deps ./python
POLYPACK_BIN="$bin" "$venv/bin/python" -m pytest -q -p no:cacheprovider python/tests
