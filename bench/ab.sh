#!/usr/bin/env bash
# Times two tandem builds in turn, RUNS times each, at one config, and prints each build's best
# and all medians: on a machine whose speed drifts (a shared VM can move 2x within an hour),
# only figures taken alternately in one run compare.
#
#   bench/ab.sh CONFIG BUILD_A BUILD_B [RUNS]   e.g. bench/ab.sh ur5 old/tandem target/release/tandem 8
set -euo pipefail
if [ $# -lt 3 ]; then
    sed -n '2,6p' "$0" >&2
    exit 2
fi
config=$1 a=$2 b=$3 runs=${4:-8}
for _ in $(seq "$runs"); do
    for build in "$a" "$b"; do
        median=$("$build" bench --config "$config" --steps 5000 | sed -nE 's/.*median step ([0-9.]+).*/\1/p')
        echo "$build $median"
    done
done | awk '{ if (!($1 in best) || $2 + 0 < best[$1]) best[$1] = $2 + 0; all[$1] = all[$1] " " $2 }
    END { for (k in best) printf "%s: best %.2f µs; medians%s\n", k, best[k], all[k] }'
