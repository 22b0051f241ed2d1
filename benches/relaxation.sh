#!/usr/bin/env bash
# How long a sample takes to relax, and how far from the applied stress the default check leaves it
# (docs/relaxation.md): an isotropic stage to 0.5 MPa over a linear ramp, for each sample side,
# with the default relaxation check and with `stress_tolerance = 1e-3`.
#
#   benches/relaxation.sh [--seed S] [--ramp T] [SIDE ...]
#
# SIDE defaults to 16 32 64 (128 takes about 10 minutes on two cores); S to 1, T (t0) to 0.1.
# Prints per side and check: the steps to relaxed, the Love stress σ1 and σ3 against the applied
# one (%), and ε1, ε3. Builds polypack (release) first; the runs' outputs go to a temporary
# directory that is removed at the end.
set -euo pipefail
seed=1 ramp=0.1 sides=()
while [ $# -gt 0 ]; do
  case $1 in
    --seed) seed=${2:?--seed needs a value}; shift 2 ;;
    --ramp) ramp=${2:?--ramp needs a value}; shift 2 ;;
    -h | --help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) sides+=("$1"); shift ;;
  esac
done
[ ${#sides[@]} -gt 0 ] || sides=(16 32 64)
[[ $seed =~ ^[0-9]+$ ]] || { echo "relaxation.sh: --seed must be a non-negative integer, got '$seed'" >&2; exit 2; }
for side in "${sides[@]}"; do
  [[ $side =~ ^[1-9][0-9]*$ ]] || { echo "relaxation.sh: SIDE must be a positive integer, got '$side'" >&2; exit 2; }
done
here="$(cd "$(dirname "$0")/.." && pwd)"
cargo build --release --quiet --manifest-path "$here/Cargo.toml"
polypack="$here/target/release/polypack"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
printf '%6s %-16s %9s %10s %10s %11s %11s\n' side check steps "Love σ1" "Love σ3" ε1 ε3
for side in "${sides[@]}"; do
  for check in default stress; do
    extra=""
    [ "$check" = stress ] && extra="stress_tolerance = 1e-3"
    scene="$work/L${side}_$check.toml"
    cat >"$scene" <<EOF
[sample]
nx = $side
ny = $side
seed = $seed

[numerics.relaxation]
$extra

[[stages]]
name = "isotropic"
kind = "isotropic"
pressure = 0.5
ramp_time = $ramp
EOF
    # The stage line: name, σ1, σ3, Love σ1, Love σ3, ε1, ε3, N, steps, wall, outcome.
    "$polypack" --quiet run "$scene" --out "$work/out_L${side}_$check" |
      awk -v side="$side" -v check="$check" '$1 == "isotropic" {
        label = (check == "stress") ? "stress 1e-3" : "default"
        # The outcome is "relaxed", "failed" or the two words "not relaxed".
        k = ($(NF-1) == "not") ? NF - 1 : NF
        if ($NF != "relaxed" || k < NF) label = label " (" (k < NF ? "not relaxed" : $NF) ")"
        printf "%6d %-16s %9d %+9.2f%% %+9.2f%% %11s %11s\n", side, label, $(k-2),
          100 * ($4 / $2 - 1), 100 * ($5 / $3 - 1), $6, $7
      }'
  done
done
