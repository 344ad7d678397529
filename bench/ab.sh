#!/usr/bin/env bash
# Times two tandem builds, RUNS times each, at one config, and prints each build's best and all
# medians, then the median over the runs of B's time over A's: on a machine whose speed drifts
# (a shared VM can move 2x within minutes), only figures taken in one run compare, and the
# paired ratio is the steadiest of them.
#
#   bench/ab.sh [--together] CONFIG BUILD_A BUILD_B [RUNS]
#       e.g. bench/ab.sh --together ur5 old/tandem target/release/tandem 6
#
# By default the builds run in turn. With --together they run at the same time, one on each
# of the first two cores (swapping cores every run), so that both see the same state of the
# machine: their ratios then agree to about 2 %, against 5-10 % in turn, but both run slower
# than alone (the cores share the machine), so read only the ratio.
set -euo pipefail
together=0
if [ "${1:-}" = "--together" ]; then
    together=1
    shift
fi
if [ $# -lt 3 ]; then
    sed -n '2,13p' "$0" >&2
    exit 2
fi
config=$1 a=$2 b=$3 runs=${4:-8}
median_of() { sed -nE 's/.*median step ([0-9.]+).*/\1/p' "$1"; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq "$runs"); do
    if [ "$together" = 1 ]; then
        ca=$(( r % 2 )) cb=$(( (r + 1) % 2 ))
        taskset -c "$ca" "$a" bench --config "$config" --steps 20000 > "$out/a" &
        taskset -c "$cb" "$b" bench --config "$config" --steps 20000 > "$out/b" &
        wait
    else
        "$a" bench --config "$config" --steps 5000 > "$out/a"
        "$b" bench --config "$config" --steps 5000 > "$out/b"
    fi
    echo "$a $(median_of "$out/a")"
    echo "$b $(median_of "$out/b")"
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
