//! A sensor that goes quiet: the loop reports it once the silence is long enough, and with
//! `hold_when_silent` stops the robot until samples come again. Also `max_polls = 0`.

mod common;

use common::*;
use tandem_firmware_sim::{
    replay::{RecordingActuator, RecordingLog},
    Config, Counters, Devices, Event, Firmware,
};

struct Ran {
    counters: Counters,
    events: Vec<Event>,
    commands: u32,
    stops: u32,
}

fn run(config: Config, gap: (u64, u64), ticks: u32) -> Ran {
    run_on(Stall::after(0, 0), config, gap, ticks)
}

fn run_on(clock: Stall, config: Config, gap: (u64, u64), ticks: u32) -> Ran {
    let rows = recording();
    let mut storage = Box::new(Storage158::new());
    let mut out = vec![0.0f32; JOINTS * ticks as usize];
    let mut devices = Devices {
        clock,
        sensor: Gap {
            inner: sensor(&rows),
            from: gap.0,
            to: gap.1,
        },
        actuator: RecordingActuator::<JOINTS>::new(&mut out),
        log: RecordingLog::<1024>::new(),
    };
    let mut fw: Firmware<N, E, M> = Firmware::boot(MODEL, &mut storage, config, &mut devices);
    fw.run(&mut devices, ticks);
    Ran {
        counters: *fw.counters(),
        events: devices.log.events().to_vec(),
        commands: devices.actuator.commands(),
        stops: devices.actuator.stops(),
    }
}

fn silent_events(events: &[Event]) -> Vec<(u32, u32)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::SensorSilent { tick, ticks } => Some((*tick, *ticks)),
            _ => None,
        })
        .collect()
}

#[test]
fn a_silent_sensor_is_reported_once_and_by_default_the_robot_plays_on() {
    // It had gone unnoticed: 200 predict-only ticks, no event, no stop.
    let ticks = recording_len() as u32;
    let ran = run(Config::default(), GAP, ticks);
    assert_eq!(ran.counters.missing, 200, "{:?}", ran.counters);
    // Tick 60 is the first without a sample; the 120th in a row is tick 179.
    assert_eq!(silent_events(&ran.events), vec![(179, 120)]);
    assert_eq!((ran.commands, ran.stops), (ticks, 0));
    // Off: no event at all.
    let off = Config {
        silence_ticks: 0,
        ..Config::default()
    };
    assert!(silent_events(&run(off, GAP, ticks).events).is_empty());
}

#[test]
fn with_hold_when_silent_the_robot_stops_until_samples_come_again() {
    let ticks = recording_len() as u32;
    let hold = Config {
        hold_when_silent: true,
        ..Config::default()
    };
    let ran = run(hold, GAP, ticks);
    assert_eq!(silent_events(&ran.events), vec![(179, 120)]);
    // Ticks 179 ..= 259 send nothing; the actuator is stopped once; tick 260 commands again.
    assert_eq!(ran.counters.held, 81, "{:?}", ran.counters);
    assert_eq!((ran.commands, ran.stops), (ticks - 81, 1));
    assert_eq!(ran.counters.commands, ticks - 81);
    // A second silence (the recording's 300 samples are over) is reported again.
    let twice = run(hold, GAP, ticks + 130);
    assert_eq!(silent_events(&twice.events), vec![(179, 120), (419, 120)]);
    assert_eq!(twice.stops, 2);
}

#[test]
fn max_polls_of_zero_is_taken_as_one_not_as_a_disconnected_sensor() {
    // 0 had polled nothing: every tick missing, without a word.
    let zero = Config {
        max_polls: 0,
        silence_ticks: 0,
        ..Config::default()
    };
    let ran = run(zero, (0, 0), 100);
    assert_eq!((ran.counters.missing, ran.counters.updates), (0, 100));
}

#[test]
fn the_ticks_a_stall_catches_up_are_not_silence() {
    // A 2 s stall at tick 100: the 240 ticks it passed over run back to back, most without a
    // new sample, but no time passes between them. Counted in ticks, that had read as a silent
    // sensor (and, held, stopped the robot).
    let hold = Config {
        hold_when_silent: true,
        ..Config::default()
    };
    let ran = run_on(
        Stall::after(100, 2_000_000),
        hold,
        (0, 0),
        recording_len() as u32,
    );
    assert!(ran.counters.late > 200, "{:?}", ran.counters);
    assert!(silent_events(&ran.events).is_empty(), "{:?}", ran.events);
    assert_eq!((ran.counters.held, ran.stops), (0, 0));
}
