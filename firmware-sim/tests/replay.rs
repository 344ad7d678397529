//! The firmware loop replaying the board's recording through the mock clock, sensor and
//! actuator: outputs every tick, determinism, and the impairments a real sensor brings.

mod common;

use common::*;
use tandem_core::PHASE;
use tandem_firmware_sim::{
    replay::{Impairments, ReplaySensor, Rows},
    Event,
};

/// Every sample that entered the queue is accounted for exactly once, and every tick either
/// took a sample or had none.
fn assert_balanced(run: &Run) {
    let c = &run.counters;
    let taken = c.updates + c.outliers + c.non_finite + c.rejected;
    assert_eq!(c.received, c.overruns + c.stale + taken, "{c:?}");
    assert_eq!(c.ticks, c.missing + taken, "{c:?}");
}

fn assert_commands_every_tick(run: &Run, ticks: u32) {
    assert_eq!(run.fault, None);
    assert_eq!(run.counters.ticks, ticks);
    assert_eq!(run.counters.commands, ticks);
    assert_eq!((run.received, run.lost, run.stops), (ticks, 0, 0));
    assert_eq!(run.commands.len(), JOINTS * ticks as usize);
    assert!(run.commands.iter().all(|v| v.is_finite()));
}

fn impaired(seed: u64) -> Impairments {
    Impairments {
        seed,
        drop_probability: 0.1,
        jitter_us: 6_000,
        noise_std: 0.002,
    }
}

#[test]
fn every_tick_sends_a_finite_joint_command() {
    let rows = recording();
    let ticks = recording_len() as u32;
    let run = replay(MODEL, sensor(&rows), ticks);
    assert_commands_every_tick(&run, ticks);
    assert_eq!(run.counters.updates, ticks, "each tick gets its own sample");
    assert_eq!(run.counters.missing + run.counters.stale, 0);
    assert!(matches!(
        run.events[..],
        [Event::Booted {
            n: 158,
            e: 45,
            m: 3
        }]
    ));
    assert_balanced(&run);
    // The phase has run through the interaction: every member ends near δ = 1.
    let phases: Vec<f32> = run.ensemble.chunks_exact(N).map(|x| x[PHASE]).collect();
    assert!(phases.iter().all(|&d| d > 0.9), "{phases:?}");
}

#[test]
fn the_replay_reproduces_the_board_assets_expected_output() {
    let run = replay(
        MODEL,
        ReplaySensor::new(Rows::LittleEndian(RECORDING), RATE_HZ),
        300,
    );
    let expected: Vec<u32> = values(EXPECTED).iter().map(|v| v.to_bits()).collect();
    assert!(
        run.command_bits() == expected,
        "board/assets/expected.f32 is stale (tandem-core's numerics or the assets changed): \
         regenerate with `cargo run -p tandem-firmware-sim --example make_assets -- board/assets`"
    );
}

#[test]
fn the_same_seed_gives_the_same_bits() {
    let rows = recording();
    let ticks = recording_len() as u32;
    let run = |seed| replay(MODEL, sensor(&rows).with_impairments(impaired(seed)), ticks);
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a.command_bits(), b.command_bits());
    assert_eq!(a.ensemble_bits(), b.ensemble_bits());
    assert_eq!(a.counters, b.counters);
    assert_ne!(
        a.command_bits(),
        c.command_bits(),
        "another seed, other impairments"
    );
    for r in [&a, &c] {
        assert_commands_every_tick(r, ticks);
        assert_balanced(r);
        assert!(
            r.dropped_by_sensor > 0 && r.counters.stale > 0,
            "{:?}",
            r.counters
        );
    }
}

#[test]
fn dropped_samples_are_counted_and_the_loop_predicts_over_them() {
    let rows = recording();
    let ticks = recording_len() as u32;
    let drops = Impairments {
        drop_probability: 0.25,
        ..Impairments::NONE
    };
    let run = replay(MODEL, sensor(&rows).with_impairments(drops), ticks);
    assert_commands_every_tick(&run, ticks);
    assert!(run.dropped_by_sensor > 40, "{}", run.dropped_by_sensor);
    assert_eq!(run.counters.missing, run.dropped_by_sensor);
    assert_eq!(run.counters.updates, ticks - run.dropped_by_sensor);
    assert_balanced(&run);
}

#[test]
fn a_burst_beyond_the_queue_is_counted_as_overruns_and_the_loop_runs_on() {
    let rows = recording();
    let ticks = recording_len() as u32;
    // Rows 100..110 all arrive with row 100 (a sensor that stalls, then flushes 10 samples
    // into a queue of 4): 6 overruns, 3 superseded, 1 used, then 9 ticks without a sample.
    let nominal = sensor(&rows);
    let mut arrivals: Vec<u64> = (0..rows.len() / M)
        .map(|k| nominal.nominal_arrival_us(k))
        .collect();
    let burst = arrivals[100];
    arrivals[100..110].fill(burst);
    let run = replay(MODEL, sensor(&rows).with_arrivals(&arrivals), ticks);
    assert_commands_every_tick(&run, ticks);
    let c = run.counters;
    assert_eq!((c.overruns, c.stale, c.missing), (6, 3, 9), "{c:?}");
    assert_eq!(c.updates, ticks - 9);
    assert_eq!(
        run.events
            .iter()
            .filter(|e| **e == Event::Overrun { tick: 100 })
            .count(),
        6
    );
    assert_balanced(&run);
}

#[test]
fn a_non_finite_sample_is_counted_and_leaves_the_state_as_a_missing_one_would() {
    let ticks = recording_len() as u32;
    let mut with_nan = recording();
    with_nan[50 * M..51 * M].copy_from_slice(&[f32::NAN, 0.3, f32::INFINITY]);
    let mut arrivals = vec![0u64; 51];
    let nominal = sensor(&with_nan);
    for (k, a) in arrivals.iter_mut().enumerate() {
        *a = nominal.nominal_arrival_us(k);
    }
    arrivals[50] = ReplaySensor::<M>::NEVER;

    let nan = replay(MODEL, sensor(&with_nan), ticks);
    let missing = replay(MODEL, sensor(&with_nan).with_arrivals(&arrivals), ticks);

    assert_commands_every_tick(&nan, ticks);
    assert_eq!((nan.counters.non_finite, nan.counters.missing), (1, 0));
    assert_eq!(
        (missing.counters.non_finite, missing.counters.missing),
        (0, 1)
    );
    assert!(nan.events.contains(&Event::NonFinite { tick: 50, dof: 0 }));
    assert_eq!(nan.ensemble_bits(), missing.ensemble_bits());
    assert_eq!(nan.command_bits(), missing.command_bits());
    assert_balanced(&nan);
}

/// A tracker dropout of many NaN samples is reported once (each counted), and again after a
/// finite sample (every tick of it had been an event: 190 of them for a 1.6 s dropout).
#[test]
fn non_finite_samples_are_reported_once_a_stretch() {
    let ticks = recording_len() as u32;
    let mut rows = recording();
    for k in (50..60).chain(70..72) {
        rows[k * M] = f32::NAN;
    }
    let run = replay(MODEL, sensor(&rows), ticks);
    assert_eq!(run.counters.non_finite, 12);
    let reported: Vec<&Event> = run
        .events
        .iter()
        .filter(|e| matches!(e, Event::NonFinite { .. }))
        .collect();
    assert_eq!(
        reported,
        [
            &Event::NonFinite { tick: 50, dof: 0 },
            &Event::NonFinite { tick: 70, dof: 0 }
        ]
    );
}

#[test]
fn a_late_tick_is_counted_and_the_loop_catches_up() {
    let rows = recording();
    let ticks = recording_len() as u32;
    // Overshooting one deadline by two periods: a tick that ran long.
    let clock = Stall::after(20, 2 * 8_334);
    let mut storage = Box::new(Storage158::new());
    let run = replay_on(MODEL, &mut storage, clock, sensor(&rows), ticks);
    assert_commands_every_tick(&run, ticks);
    // Tick 19 ran two periods late; tick 20 starts late too, then the schedule holds again.
    assert_eq!(run.counters.late, 2, "{:?}", run.counters);
    assert!(run.counters.stale >= 1);
    assert_balanced(&run);
}
