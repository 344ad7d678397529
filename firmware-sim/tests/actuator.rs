//! An actuator that does not take a command (a bus error, a drive in fault) is heard: each
//! refusal counted, each stretch of them reported once, and after a few in a row the robot
//! stopped; the loop keeps commanding, so a drive that comes back is driven again. A stop the
//! drives did not take is heard too, and asked for again every tick until they take it.

mod common;

use common::*;
use tandem_core::Estimate;
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingLog, ReplaySensor, Rows},
    Actuator, ActuatorError, Config, Counters, Devices, Event, Firmware,
};

/// Refuses the commands of the ticks in `refused` (counted from 0) with code 0x2a, and the
/// stops in `stops_refused` (counted from 0 over the calls of `stop`) with code 0x51.
struct Flaky {
    refused: std::ops::Range<u32>,
    stops_refused: std::ops::Range<u32>,
    calls: u32,
    taken: u32,
    /// The command calls before each stop call.
    stops: Vec<u32>,
}

impl Actuator for Flaky {
    const JOINTS: usize = JOINTS;

    fn command(&mut self, _: &Estimate<f32>) -> Result<(), ActuatorError> {
        let tick = self.calls;
        self.calls += 1;
        if self.refused.contains(&tick) {
            return Err(ActuatorError(0x2a));
        }
        self.taken += 1;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), ActuatorError> {
        let call = self.stops.len() as u32;
        self.stops.push(self.calls);
        if self.stops_refused.contains(&call) {
            return Err(ActuatorError(0x51));
        }
        Ok(())
    }
}

fn run(refused: std::ops::Range<u32>, config: Config, ticks: u32) -> (Flaky, Vec<Event>, u32, u32) {
    let (actuator, events, counters) = run_with(MODEL, refused, 0..0, config, ticks);
    (actuator, events, counters.commands, counters.command_errors)
}

fn run_with(
    model: &[u8],
    refused: std::ops::Range<u32>,
    stops_refused: std::ops::Range<u32>,
    config: Config,
    ticks: u32,
) -> (Flaky, Vec<Event>, Counters) {
    let mut storage = Box::new(Storage158::new());
    let rows = recording();
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<M>::new(Rows::Values(&rows), RATE_HZ),
        actuator: Flaky {
            refused,
            stops_refused,
            calls: 0,
            taken: 0,
            stops: Vec::new(),
        },
        log: RecordingLog::<64>::new(),
    };
    let mut firmware: Firmware<N, E, M> = Firmware::boot(model, &mut storage, config, &mut devices);
    firmware.run(&mut devices, ticks);
    let counters = *firmware.counters();
    let events = devices.log.events().to_vec();
    (devices.actuator, events, counters)
}

fn stop_failures(events: &[Event]) -> Vec<&Event> {
    events
        .iter()
        .filter(|e| matches!(e, Event::StopFailed { .. }))
        .collect()
}

#[test]
fn refused_commands_are_counted_reported_once_a_stretch_and_stop_the_robot() {
    // Ticks 5 to 9 refused: five in a row; the default stops after three.
    let (actuator, events, commands, errors) = run(5..10, Config::default(), 20);
    assert_eq!(
        (actuator.calls, actuator.taken),
        (20, 15),
        "commanded every tick"
    );
    assert_eq!((commands, errors), (15, 5));
    let failed: Vec<&Event> = events
        .iter()
        .filter(|e| matches!(e, Event::CommandFailed { .. }))
        .collect();
    assert_eq!(
        failed,
        [&Event::CommandFailed {
            tick: 5,
            code: 0x2a
        }]
    );
    // Stopped once, right after the third refusal in a row (the 8th call, tick 7), and said so
    // (a log reader had seen only the first refusal, not that the robot was stopped).
    assert_eq!(actuator.stops, [8]);
    let stopped: Vec<&Event> = events
        .iter()
        .filter(|e| matches!(e, Event::StoppedAfterRefusals { .. }))
        .collect();
    assert_eq!(
        stopped,
        [&Event::StoppedAfterRefusals {
            tick: 7,
            refused: 3
        }]
    );

    // Two stretches: each reported; a stretch shorter than three does not stop the robot.
    let (actuator, events, _, errors) = run(3..5, Config::default(), 20);
    assert_eq!(errors, 2);
    assert!(actuator.stops.is_empty(), "{:?}", actuator.stops);
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(e, Event::CommandFailed { .. }))
            .count(),
        1
    );

    // 0: never stopped, still counted and reported.
    let config = Config {
        stop_after_refused_commands: 0,
        ..Config::default()
    };
    let (actuator, _, _, errors) = run(0..20, config, 20);
    assert_eq!((errors, actuator.taken), (20, 0));
    assert!(actuator.stops.is_empty());
    // 1: stopped at the first refusal of each stretch.
    let config = Config {
        stop_after_refused_commands: 1,
        ..Config::default()
    };
    let (actuator, _, _, _) = run(2..4, config, 20);
    assert_eq!(actuator.stops, [3]);
}

#[test]
fn an_actuator_that_takes_every_command_changes_nothing() {
    let (actuator, events, commands, errors) = run(0..0, Config::default(), 50);
    assert_eq!((actuator.taken, commands, errors), (50, 50, 0));
    assert!(actuator.stops.is_empty());
    assert!(!events
        .iter()
        .any(|e| matches!(e, Event::CommandFailed { .. })));
}

#[test]
fn a_stop_the_drives_did_not_take_is_asked_for_again_every_tick_until_they_take_it() {
    // Ticks 5 to 14 refused: stopped after the third (tick 7); the first three stops refused,
    // so asked for again at ticks 8, 9 and 10, where the drives take it; not again after.
    let (actuator, events, counters) = run_with(MODEL, 5..15, 0..3, Config::default(), 20);
    assert_eq!(actuator.stops, [8, 9, 10, 11]);
    assert_eq!(counters.stop_errors, 3);
    assert_eq!(
        stop_failures(&events),
        [&Event::StopFailed {
            tick: 7,
            code: 0x51
        }]
    );
    // The commands taken again from tick 15 on, as before.
    assert_eq!((counters.commands, counters.command_errors), (10, 10));

    // Drives that take a command again end the asking: the robot is driven, not stopped.
    let (actuator, _, counters) = run_with(MODEL, 5..9, 0..100, Config::default(), 20);
    assert_eq!(
        actuator.stops,
        [8, 9],
        "stopped at tick 7, asked again at 8"
    );
    assert_eq!((counters.stop_errors, counters.commands), (2, 16));

    // A stop the drives take at once is not reported.
    let (_, events, counters) = run_with(MODEL, 5..15, 0..0, Config::default(), 20);
    assert_eq!(counters.stop_errors, 0);
    assert!(stop_failures(&events).is_empty());
}

#[test]
fn a_refused_model_asks_for_the_stop_every_tick_until_the_drives_take_it() {
    let mut corrupted = MODEL.to_vec();
    let last = corrupted.len() - 1;
    corrupted[last] ^= 0xff;
    // The stop at boot and those of ticks 0 and 1 refused; taken at tick 2.
    let (actuator, events, counters) = run_with(&corrupted, 0..0, 0..3, Config::default(), 10);
    assert_eq!(actuator.stops.len(), 4, "boot, then ticks 0, 1 and 2");
    assert_eq!(actuator.calls, 0, "never commanded");
    assert_eq!(counters.stop_errors, 3);
    assert_eq!(
        stop_failures(&events),
        [&Event::StopFailed {
            tick: 0,
            code: 0x51
        }]
    );
}
