//! A stack bound for the loop: boot and a full impaired replay run on a thread with a small
//! stack (the ensemble lives outside it, as in the board's `static`). Unoptimised test builds
//! use several times the stack of the release image, so this is a loose upper bound; the board
//! image measures its own high-water mark (board/README.md).

mod common;

use common::*;
use tandem_firmware_sim::replay::{Impairments, ManualClock};

/// Stack of the thread that runs the loop: 40 KiB unoptimised (32 KiB stopped being enough when
/// the basis recurrence came in, 36 KiB when the host's basis values went to 8 members side by
/// side, 64 functions × 8 values per space; unoptimised frames keep every temporary; 36 KiB
/// still fails with 16 members on an AVX-512 host), 16 KiB optimised. glibc raises a request
/// below its minimum thread stack (16 KiB, plus the TLS) to that minimum, so the optimised
/// bound cannot be set lower than 16 KiB (it had read 8 KiB, which checked the same); the loop
/// runs within it with 8 or 16 members side by side (tandem-core's `MEMBER_LANES`) at
/// 984361b, where 4f42cad (16 members, before the cross-covariance took the head maximum) had
/// needed more than 26 KiB (28 KiB ran). Session 17's group dots (0bae417) broke both bounds
/// at 16 members (tried on an AVX2 host with the count forced to 16); with the two spaces'
/// basis values in one set of rows it fits both again (36 KiB unoptimised does not). The board
/// image, one member at a time, measures its own high-water mark (6.2 KiB). All include the
/// test harness's own use of the thread.
const STACK_BOUND: usize = if cfg!(debug_assertions) {
    40 * 1024
} else {
    16 * 1024
};

#[test]
fn the_loop_runs_within_the_stack_bound() {
    let rows = recording();
    let ticks = recording_len() as u32;
    let mut storage = Box::new(Storage158::new());
    let impairments = Impairments {
        seed: 5,
        drop_probability: 0.1,
        jitter_us: 6_000,
        noise_std: 0.002,
    };
    let run = std::thread::scope(|s| {
        std::thread::Builder::new()
            .stack_size(STACK_BOUND)
            .spawn_scoped(s, || {
                replay_on(
                    MODEL,
                    &mut storage,
                    ManualClock::new(),
                    sensor(&rows).with_impairments(impairments),
                    ticks,
                )
            })
            .expect("spawn")
            .join()
            .expect("the loop overflowed its stack or panicked")
    });
    assert_eq!(run.counters.commands, ticks);
}
