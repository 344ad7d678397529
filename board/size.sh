#!/usr/bin/env bash
# Builds the board image and prints its flash and RAM use (text, data, bss, stack), the symbols
# an emulator reads, and any panic path that is linked in.
#
#   board/size.sh                    build, then report
#   board/size.sh --stack BYTES      also count a measured stack high-water mark (TANDEM_STACK_USED)
#   board/size.sh --deny-panics      fail if any panic-family symbol is linked
#   board/size.sh --no-build         report on the image already built
#   board/size.sh --instructions     also count instructions per tick and per filter step in
#                                    the emulated run (emulate.py without --no-count: ~1 minute)
#   board/size.sh --deny-over-budget as --instructions, and fail when the largest step is over
#                                    issue 7's 300,000 instructions
#   board/size.sh --assets DIR       build with DIR's model.tdm and recording.f32 in place of
#                                    board/assets' (TANDEM_BOARD_ASSETS), compare the run with
#                                    DIR/expected.f32 (e.g. a folder make_assets wrote)
#   board/size.sh --check-figures diagonal|full
#                                    as --instructions, and fail when the largest step, the
#                                    stack high-water mark or the other RAM is more than 2 % off
#                                    what host/src/board.rs quotes for that fusion (the figures
#                                    `tandem inspect` prints); `full` wants full-fusion assets
#
# Needs only cargo and python3 (the ELF is parsed with Python's standard library). Where the
# `unicorn` Python package is installed, the image is also run (emulate.py) and the stack
# high-water mark it measured is counted, unless --stack is given.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build=1
count=--no-count
# The image's assets: TANDEM_BOARD_ASSETS (relative to board/, as build.rs reads it) or --assets.
assets="${TANDEM_BOARD_ASSETS:-assets}"
case "$assets" in /*) ;; *) assets="$here/$assets" ;; esac
args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --no-build) build=0 ;;
        --instructions) count= ;;
        --deny-over-budget) count=--deny-over-budget ;;
        --check-figures)
            case "${2:-}" in
                diagonal | full) ;;
                *) echo "error: --check-figures needs diagonal or full" >&2; exit 2 ;;
            esac
            [ "$count" = --no-count ] && count=
            args+=(--check-figures "$2")
            shift
            ;;
        --assets)
            [ $# -gt 1 ] || { echo "error: --assets needs a folder" >&2; exit 2; }
            assets="$(cd "$2" && pwd)" || exit 2
            shift
            ;;
        *) args+=("$1") ;;
    esac
    shift
done
case " ${args[*]-} " in
    *" --stack "*" --check-figures "* | *" --check-figures "*" --stack "*)
        echo "error: --check-figures needs the emulated run, which --stack BYTES skips" >&2
        exit 2
        ;;
esac
for file in model.tdm recording.f32; do
    if [ ! -f "$assets/$file" ]; then
        echo "error: $assets/$file is not a file: the image carries a model.tdm and a recording.f32 (make_assets writes both, and the expected.f32 the run is compared with)" >&2
        exit 2
    fi
done
export TANDEM_BOARD_ASSETS="$assets"
if [ "$build" = 1 ]; then
    cargo build --release --manifest-path "$here/Cargo.toml" --target thumbv7em-none-eabihf >&2
fi
target_dir="${CARGO_TARGET_DIR:-$here/target}"
elf="$target_dir/thumbv7em-none-eabihf/release/tandem-board"
# The emulated run: where it fails, its reasons are printed (emulate.py's `error:` lines) and the
# sizes are still reported, then the script exits 1.
run_failed=0
case " ${args[*]-} " in
    *" --stack "*) ;;
    *)
        if ! python3 -c "import unicorn" 2>/dev/null; then
            echo "emulated run: not run (the unicorn Python package is missing: python3 -m pip install unicorn); sizes only"
        else
            errors="$(mktemp)"
            rc=0
            run="$(python3 "$here/emulate.py" ${count:+"$count"} "$elf" "$assets/expected.f32" 2>"$errors")" || rc=$?
            echo "emulated run (emulate.py):"
            [ -n "$run" ] && sed 's/^/  /' <<<"$run"
            if [ "$rc" != 0 ]; then
                run_failed=1
                [ -s "$errors" ] && sed 's/^/  /' "$errors"
                grep -q '^error: ' <<<"$run" || echo "  error: emulate.py exited with status $rc"
            fi
            rm -f "$errors"
            stack_used="$(sed -n 's/^stack_used //p' <<<"$run")"
            [ -n "$stack_used" ] && args+=(--stack "$stack_used")
            step_max="$(sed -nE 's/.*per filter step:.* max ([0-9,]+) over.*/\1/p' <<<"$run" | tr -d ,)"
            [ -n "$step_max" ] && args+=(--step-max "$step_max")
        fi
        ;;
esac
report=0
PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" python3 - "$elf" "$assets" "$(cd "$here/.." && pwd)/host/src/board.rs" ${args[@]+"${args[@]}"} <<'PY' || report=$?
import re, sys
from pathlib import Path

from elfinfo import SHF_ALLOC, SHF_WRITE, SHT_NOBITS, STT_FUNC, Elf, demangle

elf_path, assets, board_rs = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
opts = sys.argv[4:]
deny_panics = "--deny-panics" in opts

def option(name, parse=lambda v: int(v, 0)):
    return parse(opts[opts.index(name) + 1]) if name in opts else None

stack, step_max = option("--stack"), option("--step-max")
check = option("--check-figures", str)

FLASH, RAM = (0x0800_0000, 1024 * 1024), (0x2000_0000, 128 * 1024)
FLASH_GOAL, RAM_GOAL = 64 * 1024, 48 * 1024

try:
    image = Elf(elf_path)
except ValueError as e:
    sys.exit(str(e))
sections, symbols = image.sections, image.symbols

# Berkeley `size`: text = allocated read-only (code, constants, vector table), data = allocated
# writable with contents (also stored in flash), bss = allocated without contents.
text = sum(s["size"] for s in sections
           if s["flags"] & SHF_ALLOC and not s["flags"] & SHF_WRITE and s["type"] != SHT_NOBITS)
data_ = sum(s["size"] for s in sections
            if s["flags"] & SHF_ALLOC and s["flags"] & SHF_WRITE and s["type"] != SHT_NOBITS)
bss = sum(s["size"] for s in sections if s["flags"] & SHF_ALLOC and s["type"] == SHT_NOBITS)

def kib(n):
    return f"{n:7d} B ({n / 1024:6.1f} KiB)"

model = (assets / "model.tdm").stat().st_size
recording = (assets / "recording.f32").stat().st_size
output = symbols.get("TANDEM_OUTPUT", (0, 0, 0))[1]
flash = text + data_
firmware_flash = flash - model - recording
static_ram = data_ + bss
stack_bottom = symbols.get("_stack_end", (None,))[0]
stack_top = symbols.get("_stack_start", (None,))[0]

print(f"{elf_path.name} (thumbv7em-none-eabihf, release)")
print(f"  text  {kib(text)}  code, constants and vector table: flash")
print(f"  data  {kib(data_)}  initialised statics: flash and RAM")
print(f"  bss   {kib(bss)}  zeroed statics: RAM")
print(f"flash   {kib(flash)}  of {FLASH[1] // 1024} KiB")
print(f"  model.tdm {model} B, recording.f32 {recording} B (in {assets})")
ok = "yes" if firmware_flash < FLASH_GOAL else "NO"
print(f"  without model and recording {kib(firmware_flash)}  goal < 64 KiB: {ok}")
print(f"RAM     {kib(static_ram)}  static, of {RAM[1] // 1024} KiB")
print(f"  of which TANDEM_OUTPUT {output} B: the replay's record, not part of the firmware")
if stack_bottom is not None and stack_top is not None:
    print(f"stack   painted 0x{stack_bottom:08x}..0x{stack_top:08x} "
          f"({stack_top - stack_bottom} B) with 0xcccccccc at reset")
if stack is None:
    used = symbols.get("TANDEM_STACK_USED", (0,))[0]
    print(f"  high-water: run the image to its bkpt, then read the u32 TANDEM_STACK_USED at "
          f"0x{used:08x} (or pass --stack BYTES)")
else:
    total = static_ram - output + stack
    ok = "yes" if total < RAM_GOAL else "NO"
    print(f"  high-water {kib(stack)}")
    print(f"RAM without TANDEM_OUTPUT, with stack {kib(total)}  goal < 48 KiB: {ok}")
    print(f"RAM with TANDEM_OUTPUT and stack    {kib(total + output)}")

def quoted_figures():
    """The figures `tandem inspect` quotes, from host/src/board.rs: `pub const NAME: T = V;`
    with V a number (digits, `_`, `*`) or a pair of them."""
    quoted = {}
    for name, value in re.findall(r"pub const (\w+): [^=]+= ([^;]+);", board_rs.read_text()):
        numbers = [eval(v.replace("_", ""), {"__builtins__": {}})
                   for v in value.strip("() ").split(",")]
        quoted[name] = numbers if len(numbers) > 1 else numbers[0]
    return quoted

if check is not None and stack is None:
    # As --deny-over-budget: without the unicorn package there is nothing to compare.
    print("figures host/src/board.rs quotes: not checked (no emulated run: install unicorn)")
elif check is not None and step_max is None:
    # The run went, but found no step to count (it had passed as "no emulated run").
    sys.exit("error: figures host/src/board.rs quotes not checked: the emulated run counted no "
             "filter step (emulate.py's lines above say why)")
elif check is not None:
    q = quoted_figures()
    full = check == "full"
    stack_name = "FULL_FUSION_STACK_BYTES" if full else "DIAGONAL_STACK_BYTES"
    measured = [(f"STEP_INSTRUCTIONS.{int(full)}", q["STEP_INSTRUCTIONS"][full], step_max),
                (stack_name, q[stack_name], stack)]
    if not full:
        # OTHER_RAM_BYTES: the RAM without TANDEM_OUTPUT, less the filter's storage.
        storage = 4 * (q["E"] * q["N"] + q["E"] * q["M"] + q["M"] * q["N"])
        measured.append(("OTHER_RAM_BYTES", q["OTHER_RAM_BYTES"],
                         static_ram - output + stack - storage))
    print(f"figures host/src/board.rs quotes for the {check} fusion (tandem inspect):")
    off = []
    for name, quote, got in measured:
        good = abs(got - quote) <= 0.02 * quote
        print(f"  {name:26} {quote:8,d} measured {got:8,d} ({(got - quote) / quote:+.1%}) "
              f"within 2 %: {'yes' if good else 'NO'}")
        if not good:
            off.append(f"{name} = {got:_}")
    if off:
        sys.exit(f"error: {board_rs} quotes figures the image no longer has: set "
                 + ", ".join(off))

print("symbols (address, bytes):")
for name in ["TANDEM_OUTPUT", "TANDEM_OUTPUT_LEN", "TANDEM_STATUS", "TANDEM_FAULT",
             "TANDEM_COUNTERS", "TANDEM_STACK_USED", "_stack_end", "_stack_start"]:
    if name in symbols:
        value, size, _ = symbols[name]
        print(f"  {name:18} 0x{value:08x} {size:6d}")

panics = sorted({demangle(n) for n, (_, _, t) in symbols.items()
                 if re.search(r"panic|rust_begin_unwind|unwrap_failed|expect_failed|"
                              r"index_fail|len_mismatch_fail|str_index_overflow", n)
                 and t == STT_FUNC})
if panics:
    print(f"panic paths linked ({len(panics)}):")
    for p in panics:
        print(f"  {p}")
    if deny_panics:
        sys.exit("error: panic paths are linked into the image")
else:
    print("panic paths linked: none")
PY
if [ "$report" != 0 ]; then
    exit "$report"
fi
if [ "$run_failed" = 1 ]; then
    echo "error: the emulated run did not pass (its error lines above)" >&2
    exit 1
fi
