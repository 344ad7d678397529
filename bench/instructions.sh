#!/usr/bin/env bash
# Instructions per filter step on the host, counted by valgrind's callgrind: the same figure on
# every run, where times on a shared VM move by 2x within minutes (session 17's machine). Use it
# to compare two builds of a change that keeps the results; it says nothing of how fast those
# instructions run (cache misses, dependency chains), so confirm with bench/ab.sh when the
# machine allows.
#
#   bench/instructions.sh [--bin BUILD] [SIZE...]
#       SIZE: ur5, iiwa (at E = 140, the size of issue 7's target), handwriting (at its
#       config's E = 80; bench/compare.py times it at 100), or a config file; default ur5
#       iiwa handwriting. BUILD: a tandem binary; without one the workspace's release build,
#       brought up to date first (cargo build --release, which does nothing when it is).
#
# Counts what `tandem bench --steps 2000` runs inside `Filter::step_masked` (predict, update and
# outputs of every step; not the training before them) and divides by the 2000 steps.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=
if [ "${1:-}" = "--bin" ]; then
    if [ $# -lt 2 ]; then
        echo "--bin needs a tandem binary" >&2
        exit 2
    fi
    # Paths as the caller gave them, before the cd below.
    bin=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")
    shift 2
fi
sizes=()
for size in "$@"; do
    # A config file named relative to the caller's directory (the built-in names stay as they
    # are).
    if [ -f "$size" ]; then
        size=$(cd "$(dirname "$size")" && pwd)/$(basename "$size")
    fi
    sizes+=("$size")
done
[ ${#sizes[@]} -gt 0 ] || sizes=(ur5 iiwa handwriting)
if ! command -v valgrind > /dev/null; then
    echo "valgrind is not installed (apt-get install valgrind)" >&2
    exit 2
fi
cd "$root"
if [ -z "$bin" ]; then
    cargo build --release -q -p tandem-host
    bin=${CARGO_TARGET_DIR:-target}/release/tandem
fi
steps=2000
for size in "${sizes[@]}"; do
    ensemble=()
    [ "$size" = iiwa ] && ensemble=(--ensemble 140)
    # ${a[@]+...}: an empty array under `set -u` on bash before 4.4.
    out=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null \
        '--toggle-collect=*Filter*step_masked*' \
        "$bin" bench --config "$size" --steps "$steps" ${ensemble[@]+"${ensemble[@]}"} 2>&1) || {
        echo "$out" >&2
        exit 1
    }
    total=$(sed -nE 's/.*Collected : ([0-9]+).*/\1/p' <<< "$out")
    shape=$(sed -nE 's/^(N = [0-9]+, E = [0-9]+, M = [0-9]+, f[0-9]+):.*/\1/p' <<< "$out")
    if [ -z "$total" ] || [ "$total" = 0 ]; then
        echo "$size: callgrind counted nothing inside Filter::step_masked (inlined away?)" >&2
        exit 1
    fi
    printf '%-12s %s: %s instructions per step\n' "$(basename "$size")" "$shape" "$((total / steps))"
done
