//! A stack bound for the loop: boot and a full impaired replay run on a thread with a small
//! stack (the ensemble lives outside it, as in the board's `static`). Unoptimised test builds
//! use several times the stack of the release image, so this is a loose upper bound; the board
//! image measures its own high-water mark (board/README.md).

mod common;

use common::*;
use tandem_firmware_sim::replay::{Impairments, ManualClock};

/// Stack of the thread that runs the loop: 40 KiB unoptimised (32 KiB stopped being enough when
/// the basis recurrence came in, 36 KiB when the host's basis values went to 8 members side by
/// side, 64 functions × 8 values per space; unoptimised frames keep every temporary), 8 KiB
/// optimised (those basis values are on the host's path only; the loop also ran in 6 KiB when
/// this was last tightened, and the board image, one member at a time, measures 6.1 KiB
/// itself). On a CPU with AVX-512 the host takes 16 members side by side (tandem-core's
/// `MEMBER_LANES`): 32 KiB optimised (28 KiB ran, 26 KiB did not, in session 15), while 40 KiB
/// still holds unoptimised. All include the test harness's own use of the thread.
const STACK_BOUND: usize = if cfg!(debug_assertions) {
    40 * 1024
} else if cfg!(target_feature = "avx512f") {
    32 * 1024
} else {
    8 * 1024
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
