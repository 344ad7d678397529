#!/usr/bin/env python3
"""Runs the board image from reset on an emulated Cortex-M4 (the `unicorn` package:
`pip install unicorn`) until its `bkpt`, prints what it left in its TANDEM_* statics, compares
TANDEM_OUTPUT bit for bit with assets/expected.f32 (the host replay), and counts the
instructions it executed: in all, per tick and per filter step (issue 7's budget).

    python3 board/emulate.py [--no-count | --ticks K] [--cpi X] [--mhz F] [--budget N]
                             [--deny-over-budget] [ELF] [EXPECTED]

Counting hooks every translated basic block (UC_HOOK_BLOCK), not every instruction: a block's
instructions are counted once, from its Thumb-2 halfwords, and cached by address. The filter
step is found in the ELF's DWARF: every copy of `tandem_core::filter::Filter::step` (inlined or
not) gives address ranges, and a step counts everything executed from its first block until
control leaves those ranges other than by a call (calls, e.g. to `Filter::predict`, `expf` or
`memcpy`, count until they return). `Firmware::tick` is counted the same way. The whole run takes
about a minute; `--ticks K` counts the first K ticks only (then the run goes on uncounted, so
the output is still compared), `--no-count` skips the counting and takes a few seconds.

Exit status: 0 when the image finished (TANDEM_STATUS = 1), its output matches and its stack
kept within its region (and, with --deny-over-budget, no step exceeded the budget); otherwise 1,
after one `error: ...` line per reason (verdict.py: a crash with its pc and sp, a stack that
filled its region, a refused model's fault code in words, a missing or different EXPECTED, a
step over budget); 2 when unicorn is missing. Prints `stack_used BYTES` for size.sh.
"""
import argparse
import os
import re
import struct
import sys
from pathlib import Path

from elfinfo import Elf, cstr, demangle
from verdict import ERROR_RS, STATUS, Run, fault_names, problems

try:
    from unicorn import (UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_INTR, UC_MODE_MCLASS,
                         UC_MODE_THUMB, Uc, UcError)
    from unicorn.arm_const import (UC_ARM_REG_LR, UC_ARM_REG_PC, UC_ARM_REG_SP,
                                   UC_CPU_ARM_CORTEX_M4)
except ImportError:
    sys.exit(2)

HERE = Path(__file__).resolve().parent
cli = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
cli.add_argument("elf", nargs="?", type=Path,
                 default=HERE / "target/thumbv7em-none-eabihf/release/tandem-board")
cli.add_argument("expected", nargs="?", type=Path, default=HERE / "assets/expected.f32")
cli.add_argument("--no-count", action="store_true",
                 help="only run and compare (a few seconds); count no instructions")
cli.add_argument("--ticks", type=int, default=0, metavar="K",
                 help="count the first K ticks only, then run on uncounted (faster)")
cli.add_argument("--cpi", type=float, default=1.3,
                 help="cycles per instruction for the flat estimate (default 1.3)")
cli.add_argument("--mhz", type=float, default=168.0, help="core clock (default 168)")
cli.add_argument("--budget", type=int, default=300_000,
                 help="instructions allowed per filter step (default 300000, issue 7)")
cli.add_argument("--deny-over-budget", action="store_true",
                 help="exit 1 when the largest filter step exceeds --budget")
args = cli.parse_args()

FLASH, RAM, SCS = (0x0800_0000, 1 << 20), (0x2000_0000, 128 << 10), (0xE000_E000, 0x1000)
MAX_INSTRUCTIONS = 2_000_000_000
def tick_hz():
    """The image's loop rate: RATE_HZ of board/src/size.rs (120 where it cannot be read)."""
    size_rs = HERE / "src/size.rs"
    found = re.search(r"pub const RATE_HZ: u32 = (\d+);",
                      size_rs.read_text() if size_rs.is_file() else "")
    return int(found.group(1)) if found else 120


TICK_HZ = tick_hz()
COUNTERS = ["ticks", "commands", "received", "overruns", "stale", "updates", "outliers",
            "non_finite", "rejected", "missing", "held", "late", "command_errors",
            "stop_errors"]
# Demangled paths (generic arguments and hashes dropped) of the code regions that are counted.
STEP = re.compile(r"tandem_core::filter::Filter::step(_partial)?")
TICK = re.compile(r"tandem_firmware_sim::firmware::Firmware::tick")

image = Elf(args.elf)
section, symbols, functions = image.contents, image.symbols, image.functions


# --- DWARF: the address ranges of every copy of a function, inlined or not ----------------------

def uleb(data, i):
    value = shift = 0
    while True:
        b = data[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return value, i


def sleb(data, i):
    value = shift = 0
    while True:
        b = data[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return value - (1 << shift) if b & 0x40 else value, i


DW_TAG_subprogram, DW_TAG_inlined_subroutine = 0x2E, 0x1D
DW_AT_name, DW_AT_low_pc, DW_AT_high_pc, DW_AT_ranges = 0x03, 0x11, 0x12, 0x55
DW_AT_abstract_origin, DW_AT_specification, DW_AT_linkage_name = 0x31, 0x47, 0x6E
DW_AT_MIPS_linkage_name = 0x2007
WANTED = {DW_AT_name, DW_AT_low_pc, DW_AT_high_pc, DW_AT_ranges, DW_AT_abstract_origin,
          DW_AT_specification, DW_AT_linkage_name, DW_AT_MIPS_linkage_name}
FIXED = {0x0B: 1, 0x0C: 1, 0x11: 1, 0x25: 1, 0x29: 1, 0x05: 2, 0x12: 2, 0x26: 2, 0x2A: 2,
         0x27: 3, 0x2B: 3, 0x06: 4, 0x0E: 4, 0x13: 4, 0x17: 4, 0x1C: 4, 0x1D: 4, 0x1F: 4,
         0x28: 4, 0x2C: 4, 0x07: 8, 0x14: 8, 0x20: 8, 0x1E: 16, 0x19: 0, 0x21: 0}
REFS = {0x11, 0x12, 0x13, 0x14, 0x15}  # unit-relative references
UNSUPPORTED = {0x1A, 0x1B, 0x22, 0x23, 0x25, 0x26, 0x27, 0x28, 0x29, 0x2A, 0x2B, 0x2C}


def dwarf_ranges():
    """{DIE offset: [(start, end), ...]} of subprograms and inlined subroutines with code, and
    {DIE offset: (name, linkage_name, abstract_origin, specification)} to name them. DWARF 2-4
    (what rustc emits for this target); units of other versions are skipped."""
    info, abbrev = section.get(".debug_info", b""), section.get(".debug_abbrev", b"")
    strs, rngs = section.get(".debug_str", b""), section.get(".debug_ranges", b"")
    code, names, tables = {}, {}, {}
    unit = 0
    while unit + 11 <= len(info):
        length, version = struct.unpack_from("<IH", info, unit)
        end = unit + 4 + length
        if length >= 0xFFFF_FFF0 or not 2 <= version <= 4:
            unit = end if length < 0xFFFF_FFF0 else len(info)
            continue
        abbrev_at, addr_size = struct.unpack_from("<IB", info, unit + 6)
        if abbrev_at not in tables:
            table, i = {}, abbrev_at
            while True:
                number, i = uleb(abbrev, i)
                if not number:
                    break
                tag, i = uleb(abbrev, i)
                children, i = abbrev[i], i + 1
                specs = []
                while True:
                    attr, i = uleb(abbrev, i)
                    form, i = uleb(abbrev, i)
                    if not attr and not form:
                        break
                    if form == 0x21:  # implicit_const
                        _, i = sleb(abbrev, i)
                    specs.append((attr, form))
                table[number] = (tag, specs)
            tables[abbrev_at] = table
        table = tables[abbrev_at]
        base = 0
        i = unit + 11
        try:
            while i < end:
                at = i
                number, i = uleb(info, i)
                if not number:
                    continue
                tag, specs = table[number]
                values = {}
                for attr, form in specs:
                    while form == 0x16:  # indirect
                        form, i = uleb(info, i)
                    if form in UNSUPPORTED:
                        raise ValueError(f"form 0x{form:x}")
                    if form == 0x01:
                        value = int.from_bytes(info[i:i + addr_size], "little")
                        i += addr_size
                    elif form == 0x10:  # ref_addr: section offset
                        size = addr_size if version == 2 else 4
                        value = int.from_bytes(info[i:i + size], "little")
                        i += size
                    elif form in FIXED:
                        size = FIXED[form]
                        value = int.from_bytes(info[i:i + size], "little") if size else None
                        i += size
                    elif form in (0x0F, 0x15):
                        value, i = uleb(info, i)
                    elif form == 0x0D:
                        value, i = sleb(info, i)
                    elif form == 0x08:
                        value, i = cstr(info, i), info.index(b"\0", i) + 1
                    elif form in (0x09, 0x18):
                        size, i = uleb(info, i)
                        value, i = None, i + size
                    elif form in (0x0A, 0x03, 0x04):
                        width = {0x0A: 1, 0x03: 2, 0x04: 4}[form]
                        size = int.from_bytes(info[i:i + width], "little")
                        value, i = None, i + width + size
                    else:
                        raise ValueError(f"form 0x{form:x}")
                    if attr not in WANTED:
                        continue
                    if form in REFS:
                        value += unit
                    elif form == 0x0E:
                        value = cstr(strs, value)
                    values[attr] = (form, value)
                if tag == 0x11 and DW_AT_low_pc in values:  # compile unit: base address
                    base = values[DW_AT_low_pc][1]
                name = values.get(DW_AT_name, (0, None))[1]
                linkage = (values.get(DW_AT_linkage_name)
                           or values.get(DW_AT_MIPS_linkage_name) or (0, None))[1]
                origin = values.get(DW_AT_abstract_origin, (0, None))[1]
                spec = values.get(DW_AT_specification, (0, None))[1]
                if name or linkage or origin or spec:
                    names[at] = (name, linkage, origin, spec)
                if tag not in (DW_TAG_subprogram, DW_TAG_inlined_subroutine):
                    continue
                spans = []
                if DW_AT_ranges in values:
                    j, offset = values[DW_AT_ranges][1], base
                    while j + 8 <= len(rngs):
                        lo, hi = struct.unpack_from("<II", rngs, j)
                        j += 8
                        if not lo and not hi:
                            break
                        if lo == 0xFFFF_FFFF:
                            offset = hi
                        else:
                            spans.append((lo + offset, hi + offset))
                elif DW_AT_low_pc in values and DW_AT_high_pc in values:
                    lo = values[DW_AT_low_pc][1]
                    form, hi = values[DW_AT_high_pc]
                    spans.append((lo, hi if form == 0x01 else lo + hi))
                spans = [(lo, hi) for lo, hi in spans if lo < hi and lo]
                if spans:
                    code[at] = spans
        except (ValueError, KeyError, IndexError):
            pass  # a unit this parser cannot read: its remaining entries are not looked at
        unit = end
    return code, names


def path_of(die, names):
    """The demangled path of the function a DIE is (a copy of)."""
    for _ in range(16):
        name, linkage, origin, spec = names.get(die, (None, None, None, None))
        if linkage:
            return demangle(linkage)
        if origin is None and spec is None:
            return name
        die = origin if origin is not None else spec
    return None


def regions(code, names, *patterns):
    """For each pattern: the sorted, merged address ranges of every copy of the functions whose
    path matches it, and how many copies there are; from DWARF (`dwarf_ranges`), else from the
    symbol table."""
    found = [([], 0) for _ in patterns]
    for die, spans in code.items():
        path = path_of(die, names)
        for k, pattern in enumerate(patterns):
            if path and pattern.fullmatch(path):
                found[k] = (found[k][0] + spans, found[k][1] + 1)
    for k, pattern in enumerate(patterns):
        if not found[k][1]:
            spans = [(lo, hi) for lo, hi, name in functions if pattern.fullmatch(demangle(name))]
            found[k] = (spans, len(spans))
    merged = []
    for spans, copies in found:
        out = []
        for lo, hi in sorted(spans):
            if out and lo <= out[-1][1]:
                out[-1] = (out[-1][0], max(out[-1][1], hi))
            else:
                out.append((lo, hi))
        merged.append((out, copies))
    return merged


# --- Thumb-2: instruction count and a cycle estimate of each block ------------------------------

def timing(hw, hw2):
    """(kind, cycles) of one instruction from the Cortex-M4 TRM's cycle table, before the
    pipeline refill of a taken branch (added when the next block does not follow on) and before
    the pipelining of neighbouring loads and stores (see `block_info`). kind: 'ls' single
    load/store, 'lsm' load/store multiple, 'branch', 'fdiv' VDIV/VSQRT, 'fmac' VFP
    multiply-accumulate, 'fp' other VFP, 'alu' anything else."""
    if hw >> 11 < 0x1D:  # 16-bit
        if (hw & 0xF000) == 0xD000 and (hw >> 8) & 0xF < 0xE or (hw & 0xF800) == 0xE000 \
                or (hw & 0xFF00) == 0x4700 or (hw & 0xF500) == 0xB100:
            return "branch", 1
        if (hw & 0xFE00) in (0xB400, 0xBC00):  # PUSH, POP
            n = bin(hw & 0x1FF).count("1")
            return ("branch" if (hw & 0xFF00) == 0xBD00 else "lsm"), 1 + n  # POP {…, pc}
        if (hw & 0xF000) == 0xC000:
            return "lsm", 1 + bin(hw & 0xFF).count("1")
        if (hw & 0xF800) == 0x4800 or (hw & 0xF000) in (0x5000, 0x6000, 0x7000, 0x8000, 0x9000):
            return "ls", 2
        return "alu", 1
    if (hw & 0xF800) == 0xF000 and hw2 & 0x8000:  # branches and miscellaneous control
        if hw2 & 0x5000 or (hw >> 6) & 0xF < 0xE:
            return "branch", 1
        return "alu", 1
    if (hw & 0xFE40) == 0xE800:  # LDM, STM
        n = bin(hw2).count("1")
        return ("branch" if hw & 0x10 and hw2 & 0x8000 else "lsm"), 1 + n
    if (hw & 0xFE40) == 0xE840:  # LDRD, STRD, LDREX, STREX, TBB, TBH
        if (hw & 0xFFF0) == 0xE8D0 and (hw2 & 0xFFE0) == 0xF000:
            return "branch", 2
        return "lsm", 3
    if (hw & 0xFE00) == 0xF800:
        return "ls", 2
    if (hw & 0xEC00) == 0xEC00 and (hw2 & 0x0E00) == 0x0A00:  # VFP (coprocessors 10, 11)
        if (hw & 0xFF00) == 0xEE00:
            if hw2 & 0x10:  # VMOV core register, VMRS, VMSR
                return "fp", 1
            opc1 = (hw >> 4) & 0xB
            if opc1 == 0x8 or opc1 == 0xB and (hw & 0xF) == 1 and (hw2 >> 6) & 3 == 3:
                return "fdiv", 14
            if opc1 in (0x0, 0x1, 0x9, 0xA):
                return "fmac", 3
            return "fp", 1
        if (hw & 0xFFE0) == 0xEC40:  # VMOV two core registers
            return "fp", 2
        if (hw & 0xFF20) == 0xED00:  # VLDR, VSTR
            return "ls", 2
        words = hw2 & 0xFF
        return "lsm", 1 + words
    if (hw & 0xFF80) == 0xFB00:  # MUL, MLA, MLS
        return "alu", 1 if (hw2 >> 12) == 0xF else 2
    if (hw & 0xFFD0) == 0xFB90 and (hw2 & 0xF0) == 0xF0:  # SDIV, UDIV: 2-12
        return "alu", 7
    return "alu", 1


KINDS = ["alu", "ls", "lsm", "branch", "fp", "fmac", "fdiv"]


def block_info(code):
    """(instructions, cycles, count of each kind) of a block of Thumb-2 code. A 32-bit
    encoding starts with a halfword whose top five bits are 0b11101, 0b11110 or 0b11111.
    Neighbouring single loads and stores pipeline: each after the first costs one cycle."""
    n = cycles = i = 0
    kinds = [0] * len(KINDS)
    previous = None
    while i + 2 <= len(code):
        hw = code[i] | code[i + 1] << 8
        wide = hw >> 11 >= 0x1D
        hw2 = code[i + 2] | code[i + 3] << 8 if wide and i + 4 <= len(code) else 0
        kind, c = timing(hw, hw2)
        if kind == "ls" and previous == "ls":
            c -= 1
        previous = kind
        kinds[KINDS.index(kind)] += 1
        n, cycles, i = n + 1, cycles + c, i + (4 if wide else 2)
    return n, cycles, tuple(kinds)


# --- The run ------------------------------------------------------------------------------------

uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
uc.ctl_set_cpu_model(UC_CPU_ARM_CORTEX_M4)
# The system control space as plain memory: the reset handler enables the FPU through CPACR.
for base, size in (FLASH, RAM, SCS):
    uc.mem_map(base, size)
for kind, off, _, paddr, filesz in image.segments:
    if kind == 1 and filesz:  # PT_LOAD, at its load (flash) address
        uc.mem_write(paddr, image.data[off:off + filesz])

stops = []
uc.hook_add(UC_HOOK_INTR, lambda uc, intno, _: (stops.append(intno), uc.emu_stop()))


class Region:
    """A code region (every copy of one function) and what the run executed in it."""

    def __init__(self, spans, copies):
        self.spans, self.copies = spans, copies
        self.entries = []  # instructions of each entry, callees included
        # The step only: its entries summed per tick. Inlined into the tick, one step is
        # entered several times (its code interleaved with the caller's), so one entry is not
        # one step; every tick of the replay runs exactly one step.
        self.per_tick = []
        self.blocks = {}  # block address: executions inside the region (the step only)
        self.taken = 0  # blocks inside the region entered by a taken branch (the step only)
        # 0 outside, 1 in its own code, 2 in a callee; the end of its last own block; the
        # callee's return address; the instructions of the entry so far.
        self.state = self.end = self.back = self.cur = 0

    def inside(self, addr):
        return any(lo <= addr < hi for lo, hi in self.spans)

    def follow(self, uc, addr, size, n, own):
        """Moves the current entry on by the block at `addr` (`n` instructions, `own` when it
        is this region's code); returns whether that ended an entry (appended to `entries`)."""
        ended = False
        if own:
            if not self.state:
                self.cur = 0
            self.state, self.end = 1, addr + size
        elif self.state == 1:
            if uc.reg_read(UC_ARM_REG_LR) & ~1 == self.end:
                self.state, self.back = 2, self.end
            else:
                ended = True
        elif self.state == 2 and addr == self.back:
            ended = True
        if ended:
            self.entries.append(self.cur)
            self.state = 0
        if self.state:
            self.cur += n
        return ended

    def close(self):
        """Ends the entry still open, if any."""
        if self.state:
            self.entries.append(self.cur)
            self.state = 0


def counting_hook(step, tick, ticks):
    """A UC_HOOK_BLOCK callback that counts instructions: all of them, and those of each entry
    into `tick` and `step`. In a region's own code it counts; leaving that code, it is a call
    when LR holds the address right after the block that left (BL, BLX), and the callee counts
    until a block starts at that return address; any other exit ends the entry. Returns the
    callback and `finish`, which closes the entries still open and gives the total and the
    block cache (address: size, instructions, in step code, in tick code). With `ticks`, it
    stops the emulation once that many ticks have ended."""
    cache = {}
    total = last = taken = 0
    marks = [0]  # step entries already summed into step.per_tick
    # Entries into `tick` before the first filter step: with the tick inlined into its caller,
    # the first tick's own code can be entered and left before its step (the code layout
    # splits it), and that part belongs to the entry that holds the step.
    before = []

    def on_block(uc, addr, size, _):
        nonlocal total, last, taken
        entry = cache.get(addr)
        if entry is None or entry[0] != size:
            entry = cache[addr] = (size, block_info(bytes(uc.mem_read(addr, size)))[0],
                                   step.inside(addr), tick.inside(addr))
        _, n, in_step, in_tick = entry
        total += n
        if tick.follow(uc, addr, size, n, in_tick):
            work = sum(step.entries[marks[0]:])
            if step.spans and not step.entries and not step.state and not before:
                before.append(tick.entries.pop())
            else:
                if before:
                    # The held-back first entry: part of this one when this one has the first
                    # step; an entry of its own when no tick steps (the safe state).
                    if work:
                        tick.entries[-1] += before.pop()
                    else:
                        tick.entries.insert(len(tick.entries) - 1, before.pop())
                step.per_tick.append(work)
                marks[0] = len(step.entries)
                if len(tick.entries) == ticks:
                    uc.emu_stop()
        step.follow(uc, addr, size, n, in_step)
        if step.state:
            step.blocks[addr] = step.blocks.get(addr, 0) + 1
            if addr != last:
                taken += 1
        last = addr + size
        if total > MAX_INSTRUCTIONS:
            uc.emu_stop()

    def finish():
        tick.close()
        # No step at all (the safe state): the entries stand as they were.
        tick.entries[:0] = before
        step.close()
        step.taken = taken
        return total, cache

    return on_block, finish


sp, reset = struct.unpack("<II", uc.mem_read(FLASH[0], 8))
uc.reg_write(UC_ARM_REG_SP, sp)
# An access outside the memory map (a stack that ran out, say) stops the run with UcError: the
# run is then reported as crashed, with the pc and sp of that moment, not as a traceback.
crash = None
try:
    if args.no_count:
        uc.emu_start(reset | 1, 0xFFFF_FFFF, count=MAX_INSTRUCTIONS)
    else:
        code, names = dwarf_ranges()
        step, tick = (Region(*found) for found in regions(code, names, STEP, TICK))
        hook, finish = counting_hook(step, tick, args.ticks)
        counting = uc.hook_add(UC_HOOK_BLOCK, hook)
        try:
            uc.emu_start(reset | 1, 0xFFFF_FFFF)
        finally:
            total, blocks = finish()
        if not stops and args.ticks and len(tick.entries) >= args.ticks:  # stopped after K ticks
            uc.hook_del(counting)
            uc.emu_start(uc.reg_read(UC_ARM_REG_PC) | 1, 0xFFFF_FFFF, count=MAX_INSTRUCTIONS)
except UcError as e:
    crash = str(e)


def word(name, index=0):
    return struct.unpack("<I", uc.mem_read(symbols[name][0] + 4 * index, 4))[0]


def painted_stack():
    """The bytes of the stack region (from `_stack_end` up to `_stack_start`, the top of RAM)
    between the top and its lowest word no longer holding the paint, and the region's size: as
    the image's own `stack_used`, but read after a crash too."""
    bottom, top = symbols["_stack_end"][0], symbols["_stack_start"][0]
    region = bytes(uc.mem_read(bottom, top - bottom))
    for at in range(0, len(region) - 3, 4):
        if region[at:at + 4] != b"\xcc\xcc\xcc\xcc":
            return top - bottom - at, top - bottom
    return 0, top - bottom


status = word("TANDEM_STATUS")
pc, sp = uc.reg_read(UC_ARM_REG_PC), uc.reg_read(UC_ARM_REG_SP)
print(f"stopped at pc 0x{pc:08x} ({'bkpt' if stops else 'crashed' if crash else 'no bkpt'})")
print(f"status {status} ({STATUS.get(status, '?')}), fault code 0x{word('TANDEM_FAULT'):04x}")
print("counters " + ", ".join(f"{n} {word('TANDEM_COUNTERS', i)}" for i, n in enumerate(COUNTERS)))
stack_used, stack_room = painted_stack()
if crash is not None:
    # A frame can move sp past painted words without writing them: at a crash, sp is a bound
    # too (the image's own TANDEM_STACK_USED is 0: it never reached its halt).
    stack_used = max(stack_used, symbols["_stack_start"][0] - sp)
print(f"stack_used {word('TANDEM_STACK_USED') or stack_used}")
written = word("TANDEM_OUTPUT_LEN")
output = bytes(uc.mem_read(symbols["TANDEM_OUTPUT"][0], 4 * written))
expected = args.expected.read_bytes() if args.expected.is_file() else None
same = output == expected
if expected is not None:
    print(f"TANDEM_OUTPUT {written} values, {'identical to' if same else 'DIFFERENT from'} "
          f"{args.expected.name} ({len(expected) // 4} values)")
if expected is not None and not same:
    for i in range(0, min(len(output), len(expected)), 4):
        if output[i:i + 4] != expected[i:i + 4]:
            got, = struct.unpack_from("<f", output, i)
            want, = struct.unpack_from("<f", expected, i)
            print(f"  first difference at value {i // 4}: {got!r} vs {want!r}")
            break
largest_step = None
budget_unchecked = False

def function_at(addr, scopes):
    """The innermost tandem_core function (inlined or not) whose code holds `addr`, else the
    symbol's."""
    for _, spans, path in scopes:
        if any(lo <= addr < hi for lo, hi in spans):
            return path
    for lo, hi, name in functions:
        if lo <= addr < hi:
            return demangle(name)
    return "?"


if not args.no_count and crash is None:
    def spread(entries):
        mean = sum(entries) / len(entries)
        return f"mean {mean:,.0f}, min {min(entries):,}, max {max(entries):,}"

    def ms(cycles):
        return cycles / (args.mhz * 1e3)

    def copies(region):
        return f"{region.copies} cop{'y' if region.copies == 1 else 'ies'}"

    period = 1e3 / TICK_HZ
    partial = bool(args.ticks) and len(tick.entries) == args.ticks
    ticks = len(tick.entries) if partial else word("TANDEM_COUNTERS", 0)
    print(f"instructions {total:,} from reset to "
          + (f"the end of tick {ticks} (counted no further; the rest of the run was not)"
             if partial else "the bkpt")
          + " (all of each executed block's instructions, IT-skipped ones included)")
    if tick.entries:
        print(f"  outside Firmware::tick (boot: model decode{'' if partial else '; halt'}) "
              f"{total - sum(tick.entries):,}")
    print(f"  per tick: {total / max(ticks, 1):,.0f} (all / {ticks} ticks)" + (
        f"; in Firmware::tick ({copies(tick)}, callees included) {spread(tick.entries)}"
        if tick.entries else ""))
    steps = [n for n in step.per_tick if n] or step.entries
    # Each tick enters Firmware::tick once; more entries mean the code layout fooled the
    # tracking, and then the per-tick split of the steps is wrong too (it halved them once).
    split = partial or not tick.entries or len(tick.entries) == ticks
    if not split:
        print(f"  warning: Firmware::tick was entered {len(tick.entries):,} times in {ticks:,} "
              "ticks: the per-tick and per-step figures below are not to be trusted")
    if steps:
        worst = max(steps)
        if os.environ.get("TANDEM_STEPS"):
            print("  steps: " + " ".join(str(n) for n in steps))
        mean = sum(steps) / len(steps)
        print(f"  per filter step: in Filter::step ({copies(step)}, {len(step.spans)} address "
              f"ranges, callees included; its {len(step.entries)} entries summed per tick) "
              f"{spread(steps)} over {len(steps)} steps")
        # Where the steps' instructions go, their mix, and the cycle model the mix gives.
        scopes = sorted((sum(hi - lo for lo, hi in spans), spans,
                         re.sub(r"(::\{\{closure\}\})+$", "", path_of(die, names) or ""))
                        for die, spans in code.items()
                        if (path_of(die, names) or "").startswith("tandem_core::"))
        where, mix, model = {}, [0] * len(KINDS), 2 * step.taken
        for addr, times in step.blocks.items():
            n, c, kinds = block_info(bytes(uc.mem_read(addr, blocks[addr][0])))
            at = function_at(addr, scopes)
            where[at] = where.get(at, 0) + n * times
            model += c * times
            for k, count in enumerate(kinds):
                mix[k] += count * times
        counted = sum(mix)
        top = sorted(where.items(), key=lambda kv: -kv[1])[:int(os.environ.get("TANDEM_TOP", "6"))]
        print("  step by function: " + ", ".join(
            f"{path.replace('tandem_core::', '')} {100 * count / counted:.1f} %"
            for path, count in top))
        names_of = {"alu": "integer", "ls": "load/store", "lsm": "load/store multiple",
                    "branch": "branch", "fp": "VFP add/mul/move", "fmac": "VFP multiply-add",
                    "fdiv": "VDIV/VSQRT"}
        print("  step mix: " + ", ".join(f"{names_of[k]} {100 * mix[i] / counted:.1f} %"
                                         for i, k in enumerate(KINDS)))
        cycles = worst * args.cpi
        print(f"cycles per step at an assumed CPI of {args.cpi:g} (--cpi; a usual M4F average "
              f"with the flash wait states behind the ART cache): mean {mean * args.cpi:,.0f}, "
              f"max {cycles:,.0f} = {ms(cycles):.2f} ms at {args.mhz:g} MHz "
              f"({ms(cycles) / period:.0%} of the {period:.2f} ms tick)")
        model_cpi = model / counted
        cycles = worst * model_cpi
        print(f"  cross-check, the Cortex-M4 TRM cycle counts over this mix (zero wait states; "
              f"load 2, VMLA 3, taken branch 3): CPI {model_cpi:.2f}, max {cycles:,.0f} = "
              f"{ms(cycles):.2f} ms ({ms(cycles) / period:.0%} of the tick)")
        if not split:
            # Judged on the whole run per tick instead: boot and halt included, an upper bound.
            worst = -(-total // max(ticks, 1))
        within = worst <= args.budget
        print(f"budget (issue 7): at most {args.budget:,} instructions per step "
              f"({ms(args.budget * args.cpi):.2f} ms at CPI {args.cpi:g}): largest step "
              + (f"{worst:,}" if split else
                 f"not isolated, the whole run per tick {worst:,} (an upper bound)")
              + f" = {worst / args.budget:.2f} x budget: {'yes' if within else 'NO'}")
        largest_step = worst
    else:
        print("  Filter::step not found (no DWARF, no symbol): no count per step")
        budget_unchecked = True

found = problems(Run(status=status, fault=word("TANDEM_FAULT"), stack_used=stack_used,
                     stack_room=stack_room, output=output, expected=expected,
                     expected_name=str(args.expected), crash=crash, pc=pc, sp=sp,
                     stack_bottom=symbols["_stack_end"][0], largest_step=largest_step,
                     budget=args.budget if args.deny_over_budget else None,
                     budget_unchecked=budget_unchecked,
                     fault_names=fault_names(ERROR_RS.read_text()) if ERROR_RS.is_file() else {}))
for problem in found:
    print(f"error: {problem}")
sys.exit(1 if found else 0)
