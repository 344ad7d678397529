//! An actuator that does not take a command (a bus error, a drive in fault) is heard: each
//! refusal counted, each stretch of them reported once, and after a few in a row the robot
//! stopped; the loop keeps commanding, so a drive that comes back is driven again.

mod common;

use common::*;
use tandem_core::Estimate;
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingLog, ReplaySensor, Rows},
    Actuator, ActuatorError, Config, Devices, Event, Firmware,
};

/// Refuses the commands of the ticks in `refused` (counted from 0) with code 0x2a.
struct Flaky {
    refused: std::ops::Range<u32>,
    calls: u32,
    taken: u32,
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

    fn stop(&mut self) {
        self.stops.push(self.calls);
    }
}

fn run(refused: std::ops::Range<u32>, config: Config, ticks: u32) -> (Flaky, Vec<Event>, u32, u32) {
    let mut storage = Box::new(Storage158::new());
    let rows = recording();
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<M>::new(Rows::Values(&rows), RATE_HZ),
        actuator: Flaky {
            refused,
            calls: 0,
            taken: 0,
            stops: Vec::new(),
        },
        log: RecordingLog::<64>::new(),
    };
    let mut firmware: Firmware<N, E, M> = Firmware::boot(MODEL, &mut storage, config, &mut devices);
    firmware.run(&mut devices, ticks);
    let counters = *firmware.counters();
    let events = devices.log.events().to_vec();
    (
        devices.actuator,
        events,
        counters.commands,
        counters.command_errors,
    )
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
    // Stopped once, right after the third refusal in a row (the 8th call, tick 7).
    assert_eq!(actuator.stops, [8]);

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
