#!/usr/bin/env bash
# Times two tandem builds in turn, RUNS times each, at one config, and prints each build's best
# and all medians, then the median over the runs of B's time over A's in the same run: on a
# machine whose speed drifts (a shared VM can move 2x within an hour), only figures taken
# alternately in one run compare, and the paired ratio is the steadiest of them.
#
#   bench/ab.sh CONFIG BUILD_A BUILD_B [RUNS]   e.g. bench/ab.sh ur5 old/tandem target/release/tandem 8
set -euo pipefail
if [ $# -lt 3 ]; then
    sed -n '2,7p' "$0" >&2
    exit 2
fi
config=$1 a=$2 b=$3 runs=${4:-8}
for _ in $(seq "$runs"); do
    for build in "$a" "$b"; do
        median=$("$build" bench --config "$config" --steps 5000 | sed -nE 's/.*median step ([0-9.]+).*/\1/p')
        echo "$build $median"
    done
done | awk -v a="$a" -v b="$b" '
    { if (!($1 in best) || $2 + 0 < best[$1]) best[$1] = $2 + 0; all[$1] = all[$1] " " $2 }
    $1 == a { last = $2 + 0 }
    $1 == b { ratio[++pairs] = ($2 + 0) / last }
    END {
        for (k in best) printf "%s: best %.2f µs; medians%s\n", k, best[k], all[k]
        # median of the paired ratios (insertion sort: a few dozen values)
        for (i = 2; i <= pairs; i++) { v = ratio[i]; for (j = i - 1; j >= 1 && ratio[j] > v; j--) ratio[j + 1] = ratio[j]; ratio[j + 1] = v }
        med = pairs % 2 ? ratio[(pairs + 1) / 2] : (ratio[pairs / 2] + ratio[pairs / 2 + 1]) / 2
        printf "B/A per run: median %.3f over %d runs (below 1: B is faster)\n", med, pairs
    }'
