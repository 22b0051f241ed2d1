#!/usr/bin/env bash
# Two builds of the step bench, alternated in rounds: the paired ratio of their speeds.
#
#   benches/step_ab.sh OLD NEW ROUNDS [SIDE ...]
#
# OLD and NEW are step-bench executables (`cargo bench --bench step --no-run` prints the path;
# copy it aside before building the other version). Each round runs OLD then NEW, each with
# `STEP_REPEAT=3` over the given sample sides (e.g. 32 100 316; default all), and the ratio
# NEW / OLD of particle-steps/s is taken round by round for every size, integrator and thread
# count. Printed: the median speeds of each build and the median (and range) of the paired
# ratios. On a shared host single runs scatter by tens of per cent; rounds a few seconds apart
# share most of it, so quote the paired medians (docs/performance.md).
set -euo pipefail
if [ $# -lt 3 ]; then
  sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
old=$1 new=$2 rounds=$3
shift 3
for bin in "$old" "$new"; do
  [ -x "$bin" ] || { echo "step_ab.sh: $bin is not an executable" >&2; exit 2; }
done
[[ $rounds =~ ^[1-9][0-9]*$ ]] || { echo "step_ab.sh: ROUNDS must be a positive integer, got '$rounds'" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for r in $(seq "$rounds"); do
  for which in old new; do
    bin=$old
    [ "$which" = new ] && bin=$new
    # Table lines: n, integrator, threads, contacts, steps/s, particle-steps/s, ...
    STEP_REPEAT=3 "$bin" "$@" 2>/dev/null |
      awk -v r="$r" '$1 ~ /^[0-9]+$/ && $3 ~ /^[12]$/ && $4 ~ /^[0-9]+$/ {print r, $1, $2, $3, $6}' \
        >>"$work/$which"
  done
  echo "round $r of $rounds done" >&2
done
python3 - "$work/old" "$work/new" <<'PY'
import collections, statistics, sys

def load(path):
    speeds = collections.defaultdict(dict)
    for line in open(path):
        r, n, integrator, threads, rate = line.split()
        speeds[(int(n), integrator, int(threads))][r] = float(rate)
    return speeds

old, new = load(sys.argv[1]), load(sys.argv[2])
print(f"{'particles':>9} {'integr':>7} {'threads':>7} {'old':>10} {'new':>10}  new/old paired: median (range)")
for key in sorted(old):
    rounds = [r for r in old[key] if r in new.get(key, {})]
    if not rounds:
        continue
    ratios = [new[key][r] / old[key][r] for r in rounds]
    print(f"{key[0]:>9} {key[1]:>7} {key[2]:>7} {statistics.median(old[key].values()):>10.3e} "
          f"{statistics.median(new[key].values()):>10.3e}  {statistics.median(ratios):.3f} "
          f"({min(ratios):.3f}-{max(ratios):.3f}), {len(ratios)} rounds")
PY
