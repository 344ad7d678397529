//! A silent sensor held with `hold_when_silent` on drives that do not take the first stops: the
//! stop is asked for again every held tick until the drives take it, each refusal counted, the
//! stretch reported once, and nothing asked for after it was taken. And the ticks of a hold
//! end a stretch of refused commands.

mod common;

use common::*;
use tandem_core::Estimate;
use tandem_firmware_sim::{
    replay::RecordingLog, Actuator, ActuatorError, Config, Counters, Devices, Event, Firmware,
};

/// Refuses the first `refuse` stops with code 0x51, and the commands whose call (counted from
/// 0) is in `refuse_commands` with code 0x2a.
#[derive(Default)]
struct StubbornStop {
    refuse: u32,
    refuse_commands: std::ops::Range<u32>,
    calls: u32,
    commands: u32,
    stops: u32,
}

impl Actuator for StubbornStop {
    const JOINTS: usize = JOINTS;

    fn command(&mut self, _: &Estimate<f32>) -> Result<(), ActuatorError> {
        let call = self.calls;
        self.calls += 1;
        if self.refuse_commands.contains(&call) {
            return Err(ActuatorError(0x2a));
        }
        self.commands += 1;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), ActuatorError> {
        self.stops += 1;
        if self.stops <= self.refuse {
            return Err(ActuatorError(0x51));
        }
        Ok(())
    }
}

/// What a held replay left: the counters, the events, the ticks that asked for a stop and the
/// ticks whose command the drives took.
struct Held {
    counters: Counters,
    events: Vec<Event>,
    stopped: Vec<u32>,
    commanded: Vec<u32>,
}

/// The recording through the loop with `hold_when_silent`, samples 60 ..= 259 gone ([`GAP`]):
/// silent at tick 179, held through tick 259.
fn held_replay(actuator: StubbornStop) -> Held {
    let rows = recording();
    let mut storage = Box::new(Storage158::new());
    let mut devices = Devices {
        clock: Stall::after(0, 0),
        sensor: Gap {
            inner: sensor(&rows),
            from: GAP.0,
            to: GAP.1,
        },
        actuator,
        log: RecordingLog::<1024>::new(),
    };
    let config = Config {
        hold_when_silent: true,
        ..Config::default()
    };
    let mut fw: Firmware<N, E, M> = Firmware::boot(MODEL, &mut storage, config, &mut devices);
    assert_eq!(fw.fault(), None);
    let (mut stopped, mut commanded) = (Vec::new(), Vec::new());
    for k in 0..recording_len() as u32 {
        let (stops, commands) = (devices.actuator.stops, devices.actuator.commands);
        let sent = fw.tick(&mut devices);
        let asked = devices.actuator.stops - stops;
        assert!(asked <= 1, "tick {k} asked for {asked} stops");
        if asked == 1 {
            stopped.push(k);
        }
        if devices.actuator.commands > commands {
            assert!(sent.is_some(), "tick {k}");
            commanded.push(k);
        }
    }
    Held {
        counters: *fw.counters(),
        events: devices.log.events().to_vec(),
        stopped,
        commanded,
    }
}

#[test]
fn a_stop_refused_during_a_silent_hold_is_asked_for_every_held_tick_until_taken() {
    const K: u32 = 5;
    let held = held_replay(StubbornStop {
        refuse: K,
        ..StubbornStop::default()
    });
    // Held from tick 179: its stop and the next K - 1 refused, so asked for every held tick
    // up to 179 + K, where the drives take it; no stop asked for after that.
    let expected: Vec<u32> = (179..=179 + K).collect();
    assert_eq!(held.stopped, expected);
    let counters = held.counters;
    assert_eq!(counters.stop_errors, K, "{counters:?}");
    let failed: Vec<&Event> = held
        .events
        .iter()
        .filter(|e| matches!(e, Event::StopFailed { .. }))
        .collect();
    assert_eq!(
        failed,
        [&Event::StopFailed {
            tick: 179,
            code: 0x51
        }]
    );
    // The hold itself is as with drives that stop at once: ticks 179 ..= 259 send nothing,
    // tick 260 commands again.
    let ticks = recording_len() as u32;
    assert_eq!(counters.held, 81, "{counters:?}");
    assert_eq!(counters.commands, ticks - 81);
    let expected: Vec<u32> = (0..179).chain(260..ticks).collect();
    assert_eq!(held.commanded, expected);
}

#[test]
fn a_hold_ends_a_stretch_of_refused_commands() {
    // The commands of ticks 177 and 178 refused, then the hold (179 ..= 259, no command), then
    // tick 260's refused: a stretch of its own, reported, and one refusal does not stop the
    // robot. Counted across the hold, it had been the third in a row: the robot stopped, and
    // nothing said that the drives refused again. Calls 0 ..= 178 are ticks 0 ..= 178; call
    // 179 is tick 260.
    let held = held_replay(StubbornStop {
        refuse_commands: 177..180,
        ..StubbornStop::default()
    });
    assert_eq!(held.stopped, [179], "only the hold's stop");
    let failed: Vec<u32> = held
        .events
        .iter()
        .filter_map(|e| match e {
            Event::CommandFailed { tick, .. } => Some(*tick),
            _ => None,
        })
        .collect();
    assert_eq!(failed, [177, 260]);
    assert_eq!(held.counters.command_errors, 3);
}
