"""What went wrong in an emulated run of the board image, in words (emulate.py's verdict).

Standard library only, and no emulator: `board/test_verdict.py` tests it on any machine. The
firmware's fault codes are read from the table in `firmware-sim/src/error.rs`
(`Error::code`'s documentation), so the two never disagree.
"""
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

STATUS = {0: "running", 1: "done", 2: "safe state (model refused)", 3: "panicked"}
ERROR_RS = Path(__file__).resolve().parent.parent / "firmware-sim/src/error.rs"

# What to do about a fault, where the code alone does not say.
HINTS = {
    0x0103: "the board runs f32 models: train with scalar = \"f32\"",
    0x0111: "the image is built for another size: `tandem inspect MODEL` gives the N, E, M "
            "to set in board/src/size.rs",
    0x0112: "the image is built for another size: `tandem inspect MODEL` gives the N, E, M "
            "to set in board/src/size.rs",
    0x0113: "the image is built for another size: `tandem inspect MODEL` gives the N, E, M "
            "to set in board/src/size.rs",
    0x0201: "set JOINTS in board/src/size.rs to the model's joint-space dofs "
            "(`tandem inspect MODEL`)",
    0x0202: "set RATE_HZ in board/src/size.rs to the model's rate (`tandem inspect MODEL`)",
}


def fault_names(text: str) -> dict:
    """{code: meaning} from the rows `| \\`0x0101\\` | bad magic bytes |` of a Markdown table in
    doc comments. A row of k codes whose meaning ends in a list of k items ("dimension mismatch
    in N, E, M, scratch") gives each code its item."""
    names = {}
    for codes, meaning in re.findall(r"^\s*///\s*\|\s*((?:`0x[0-9a-fA-F]+`[,\s]*)+)\|\s*(.*?)\s*\|\s*$",
                                     text, re.M):
        values = [int(c, 16) for c in re.findall(r"`(0x[0-9a-fA-F]+)`", codes)]
        if len(values) > 1:
            head, _, items = meaning.rpartition(" in ")
            parts = [p.strip() for p in items.split(",")]
            if head and len(parts) == len(values):
                names.update({v: f"{head} in {p}" for v, p in zip(values, parts)})
                continue
        names.update({v: meaning for v in values})
    return names


# How close to the statics the stack may come: a frame can move sp past painted words without
# writing them, so a high-water mark this near the region's bottom may have gone beyond it.
STACK_MARGIN = 256


def describe_fault(code: int, names: dict) -> str:
    """`0x0111 (dimension mismatch in N: HINT)`; with no table (`names` empty: error.rs not
    found beside board/), the code alone."""
    if not names:
        return f"0x{code:04x} (firmware-sim/src/error.rs, which names the codes, not found)"
    meaning = names.get(code, "not a code firmware-sim/src/error.rs lists")
    hint = HINTS.get(code)
    return f"0x{code:04x} ({meaning}{': ' + hint if hint else ''})"


@dataclass
class Run:
    """What an emulated run left behind."""
    status: int
    fault: int
    # Bytes of the painted stack region no longer holding the paint, and the region's size.
    stack_used: int
    stack_room: int
    output: bytes
    # The host replay's output, None when the file is missing.
    expected: Optional[bytes]
    expected_name: str = "expected.f32"
    # The emulator's exception, the pc and sp at that moment.
    crash: Optional[str] = None
    pc: int = 0
    sp: int = 0
    stack_bottom: int = 0
    # The largest step's instructions and the budget, when --deny-over-budget asked.
    largest_step: Optional[int] = None
    budget: Optional[int] = None
    # The count found no filter step to judge (no DWARF ranges or symbol for it).
    budget_unchecked: bool = False
    fault_names: dict = field(default_factory=dict)


def problems(run: Run) -> list:
    """Every reason the run does not pass, each one sentence; empty when it passes."""
    found = []
    below = run.crash is not None and run.stack_bottom and run.sp < run.stack_bottom
    ran_out = below or (run.stack_room > 0 and run.stack_used > run.stack_room - STACK_MARGIN)
    if run.crash is not None:
        where = f"the image crashed at pc 0x{run.pc:08x} with sp 0x{run.sp:08x}: {run.crash}"
        if ran_out:
            where += (f"; the stack ran out of room (the {run.stack_room} B between the statics "
                      f"and the top of RAM): make the recording or the model smaller")
        found.append(where)
    elif ran_out:
        found.append(f"the stack used {run.stack_used} of its {run.stack_room} B (between the "
                     f"statics and the top of RAM), within {STACK_MARGIN} B of the statics or "
                     f"into them: the figures of this run are not to be trusted; make the "
                     f"recording or the model smaller")
    if run.crash is None:
        if run.status == 2:
            found.append("the firmware refused the model at boot and stopped in the safe "
                         f"state: fault {describe_fault(run.fault, run.fault_names)}")
        elif run.status == 3:
            found.append("the image panicked (TANDEM_STATUS 3)")
        elif run.status != 1:
            found.append(f"the image did not reach its bkpt (TANDEM_STATUS {run.status}, "
                         f"{STATUS.get(run.status, '?')})")
    if run.expected is None:
        found.append(f"no {run.expected_name} to compare TANDEM_OUTPUT with: make_assets writes "
                     "it beside model.tdm and recording.f32 (cargo run -p tandem-firmware-sim "
                     "--example make_assets -- DIR --model MODEL.tdm --recording RECORDING.f32)")
    elif run.status == 1 and run.crash is None and run.output != run.expected and not ran_out:
        # (After a stack that ran into the statics the output is corrupt whatever the file.)
        found.append(f"TANDEM_OUTPUT ({len(run.output) // 4} values) is not {run.expected_name} "
                     f"({len(run.expected) // 4} values) bit for bit: was {run.expected_name} "
                     "written by make_assets for this model and recording?")
    if run.budget is not None and run.budget_unchecked:
        found.append("no filter step was found in the image (no DWARF ranges or symbol for "
                     "tandem_core::filter::Filter::step): the budget could not be checked "
                     "(--deny-over-budget)")
    if run.largest_step is not None and run.budget is not None and run.largest_step > run.budget:
        found.append(f"the largest filter step, {run.largest_step:,} instructions, is over the "
                     f"budget of {run.budget:,} (--deny-over-budget)")
    return found
