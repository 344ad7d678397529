"""Tests of verdict.py: python3 -m unittest discover -s board -p 'test_*.py' (the workspace's
`cargo test` runs them too, tests/tests/board_scripts.rs)."""
import unittest

from verdict import ERROR_RS, Run, describe_fault, fault_names, problems

NAMES = fault_names(ERROR_RS.read_text())
OUT = b"\x00\x00\x80\x3f" * 6


def run(**changes):
    fields = dict(status=1, fault=0, stack_used=6400, stack_room=92920, output=OUT,
                  expected=OUT, fault_names=NAMES)
    fields.update(changes)
    return Run(**fields)


class Verdict(unittest.TestCase):
    def test_a_good_run_passes(self):
        self.assertEqual(problems(run()), [])

    def test_every_code_of_the_firmware_is_named(self):
        self.assertEqual(NAMES[0x0101], "bad magic bytes")
        self.assertEqual(NAMES[0x0111], "dimension mismatch in N")
        self.assertEqual(NAMES[0x0112], "dimension mismatch in E")
        self.assertEqual(NAMES[0x0114], "dimension mismatch in scratch")
        self.assertEqual(NAMES[0x0202], "the model's rate is not the loop's")
        self.assertIn("train with scalar = \"f32\"", describe_fault(0x0103, NAMES))
        self.assertIn("not a code", describe_fault(0x0777, NAMES))
        self.assertIn("error.rs, which names the codes, not found", describe_fault(0x0111, {}))

    def test_a_stack_that_filled_its_region_fails(self):
        # The image still finished and matched: the stack ran into the statics all the same.
        found = problems(run(stack_used=3996, stack_room=3996))
        self.assertEqual(len(found), 1)
        self.assertIn("used 3996 of its 3996 B", found[0])
        # Within the margin of the statics: a frame may have skipped the painted words below.
        found = problems(run(stack_used=2656, stack_room=2680))
        self.assertEqual(len(found), 1)
        self.assertIn("within 256 B of the statics", found[0])
        self.assertEqual(problems(run(stack_used=6400, stack_room=6400 + 256)), [])

    def test_a_corrupt_output_after_a_stack_overrun_does_not_blame_the_file(self):
        found = problems(run(stack_used=3880, stack_room=3880, output=b"\x00" * 24))
        self.assertEqual(len(found), 1)
        self.assertNotIn("make_assets", found[0])

    def test_a_crash_with_sp_below_the_stack_says_it_ran_out(self):
        # The painted bottom words survived (the high-water scan reads 2656 of 2680 B), but sp
        # was below the stack's bottom when the run crashed.
        found = problems(run(status=0, output=b"", crash="Invalid memory write",
                             pc=0x0800_1234, sp=0x2001_f100, stack_bottom=0x2001_f438,
                             stack_used=1000, stack_room=2680))
        self.assertEqual(len(found), 1)
        self.assertIn("the stack ran out of room", found[0])

    def test_a_crash_is_named_with_the_stack_it_had(self):
        found = problems(run(status=0, output=b"", crash="Invalid memory read (UC_ERR_READ_UNMAPPED)",
                             pc=0x0800_1234, sp=0x2001_ff00, stack_bottom=0x2001_ff40,
                             stack_used=412, stack_room=412))
        self.assertEqual(len(found), 1)
        self.assertIn("crashed at pc 0x08001234", found[0])
        self.assertIn("UC_ERR_READ_UNMAPPED", found[0])
        self.assertIn("the stack ran out of room (the 412 B", found[0])

    def test_a_refused_model_names_its_fault(self):
        found = problems(run(status=2, fault=0x0111, output=b""))
        self.assertEqual(len(found), 1)
        self.assertIn("fault 0x0111 (dimension mismatch in N", found[0])
        self.assertIn("board/src/size.rs", found[0])

    def test_a_missing_expected_output_says_what_writes_it(self):
        found = problems(run(expected=None))
        self.assertEqual(len(found), 1)
        self.assertIn("no expected.f32", found[0])
        self.assertIn("make_assets", found[0])

    def test_a_different_output_fails(self):
        found = problems(run(output=OUT[:-4] + b"\x00\x00\x00\x40"))
        self.assertEqual(len(found), 1)
        self.assertIn("not expected.f32 (6 values) bit for bit", found[0])

    def test_a_budget_that_could_not_be_checked_fails(self):
        # No Filter::step in the image's DWARF or symbols (an inlining that merged it away): the
        # run had passed --deny-over-budget with no step counted at all.
        found = problems(run(budget=300_000, budget_unchecked=True))
        self.assertEqual(len(found), 1)
        self.assertIn("the budget could not be checked", found[0])
        self.assertEqual(problems(run(budget_unchecked=True)), [])

    def test_over_budget_fails_only_when_asked(self):
        self.assertEqual(problems(run(largest_step=431_025)), [])
        found = problems(run(largest_step=431_025, budget=300_000))
        self.assertEqual(found, ["the largest filter step, 431,025 instructions, is over the "
                                 "budget of 300,000 (--deny-over-budget)"])


if __name__ == "__main__":
    unittest.main()
