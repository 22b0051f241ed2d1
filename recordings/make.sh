#!/usr/bin/env bash
# Regenerates the golden recordings from their scenes (run from anywhere). Each run writes
# <name>.mcap beside its scene; tests/golden_recordings.rs checks that re-simulating the
# attached scene reproduces every decoded message exactly.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here/.."
cargo build --release --quiet
for scene in "$here"/*.toml; do
  name="$(basename "$scene" .toml)"
  tmp="$(mktemp -d)"
  ./target/release/polypack --quiet run "$scene" --out "$tmp" > /dev/null
  mv "$tmp/run.mcap" "$here/$name.mcap"
  rm -rf "$tmp"
  echo "wrote recordings/$name.mcap ($(stat -c %s "$here/$name.mcap") bytes)"
done
