//! A model the firmware cannot run gives an error code and the safe state: the actuator
//! stopped, and no command, ever.

mod common;

use common::*;
use tandem_core::{model, Storage};
use tandem_firmware_sim::{
    replay::{ManualClock, RecordingActuator, RecordingLog, ReplaySensor, Rows},
    Config, Devices, Error, Event, Firmware,
};

const TICKS: u32 = 20;

fn sensor() -> ReplaySensor<'static, M> {
    ReplaySensor::new(Rows::LittleEndian(RECORDING), RATE_HZ)
}

fn assert_safe(run: &Run, code: u16) {
    assert_eq!(run.code, code, "{:?}", run.fault);
    assert_eq!(run.fault.map(|e| e.code()), Some(code));
    assert_eq!((run.received, run.counters.commands), (0, 0));
    assert!(run.commands.is_empty());
    assert_eq!(run.stops, 1);
    assert_eq!(run.counters.ticks, TICKS, "the loop keeps its rate");
    assert!(
        matches!(run.events[..], [Event::Fault(_)]),
        "{:?}",
        run.events
    );
}

#[test]
fn a_corrupted_model_is_refused() {
    let mut bytes = MODEL.to_vec();
    bytes[MODEL.len() / 2] ^= 0x10;
    let run = replay(&bytes, sensor(), TICKS);
    assert_eq!(run.fault, Some(Error::Model(tandem_core::Error::Checksum)));
    assert_safe(&run, 0x0105);
}

#[test]
fn a_truncated_or_foreign_file_is_refused() {
    let run = replay(&MODEL[..MODEL.len() - 100], sensor(), TICKS);
    assert_safe(&run, 0x0104);
    let run = replay(&[0u8; 64], sensor(), TICKS);
    assert!(run.fault.is_some());
    assert_safe(&run, run.code);
    assert_ne!(run.code, 0);
    let run = replay(&[], sensor(), TICKS);
    assert_safe(&run, 0x0104);
}

#[test]
fn a_model_of_another_ensemble_size_is_refused() {
    // A valid model of 44 members: decoded on the host, re-encoded.
    let mut ensemble = vec![0.0f32; N * E];
    let mut params = model::decode::<f32>(MODEL, &mut ensemble).unwrap();
    params.members = 44;
    let mut bytes = vec![0u8; model::encoded_len(&params).unwrap()];
    let len = model::encode(&params, &ensemble[..44 * N], &mut bytes).unwrap();
    let run = replay(&bytes[..len], sensor(), TICKS);
    assert_eq!(
        run.fault,
        Some(Error::Model(tandem_core::Error::Dimension {
            what: b'E',
            expected: 45,
            found: 44
        }))
    );
    assert_safe(&run, 0x0112);
}

/// Boots the `ur5` model into firmware built for other sizes or another arm.
fn boot_other<const N2: usize, const E2: usize, const M2: usize, const J: usize>() -> Option<Error>
{
    let mut storage = Box::new(Storage::<f32, N2, E2, M2>::new());
    let mut out = [0.0f32; 64];
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<M2>::new(Rows::LittleEndian(RECORDING), RATE_HZ),
        actuator: RecordingActuator::<J>::new(&mut out),
        log: RecordingLog::<4>::new(),
    };
    let mut firmware: Firmware<N2, E2, M2> =
        Firmware::boot(MODEL, &mut storage, Config::default(), &mut devices);
    firmware.run(&mut devices, 5);
    assert_eq!(devices.actuator.commands(), 0);
    assert_eq!(devices.actuator.stops(), 1);
    assert_eq!(firmware.counters().ticks, 5);
    firmware.fault()
}

#[test]
fn firmware_built_for_other_sizes_refuses_the_model() {
    use tandem_core::Error::Dimension;
    let n = boot_other::<31, 45, 3, 6>();
    assert_eq!(
        n,
        Some(Error::Model(Dimension {
            what: b'N',
            expected: 31,
            found: 158
        }))
    );
    assert_eq!(n.map(|e| e.code()), Some(0x0111));
    let m = boot_other::<158, 45, 2, 6>();
    assert_eq!(m.map(|e| e.code()), Some(0x0113));
    let joints = boot_other::<158, 45, 3, 7>();
    assert_eq!(
        joints,
        Some(Error::Joints {
            expected: 7,
            found: 6
        })
    );
    assert_eq!(joints.map(|e| e.code()), Some(0x0201));
}

#[test]
fn the_same_storage_boots_again_after_a_refused_model() {
    let mut storage = Box::new(Storage158::new());
    let mut bytes = MODEL.to_vec();
    bytes[40] ^= 1;
    let bad = replay_on(&bytes, &mut storage, ManualClock::new(), sensor(), TICKS);
    assert_safe(&bad, 0x0105);
    let good = replay_on(MODEL, &mut storage, ManualClock::new(), sensor(), TICKS);
    assert_eq!((good.fault, good.counters.commands), (None, TICKS));
}

/// The `ur5` model with its training rate set to `millihertz` (none: a file that does not say).
fn trained_at(millihertz: Option<u32>) -> Vec<u8> {
    let mut ensemble = vec![0.0f32; N * E];
    let mut params = model::decode::<f32>(MODEL, &mut ensemble).unwrap();
    params.rate_millihertz = millihertz;
    let mut bytes = vec![0u8; model::encoded_len(&params).unwrap()];
    let len = model::encode(&params, &ensemble, &mut bytes).unwrap();
    bytes.truncate(len);
    bytes
}

/// The phase velocity is per sample: a model trained on 100 Hz demos, stepped at 120 Hz, would
/// run its phase 20 % fast without a word. Refused at boot, naming both rates.
#[test]
fn a_model_trained_at_another_rate_is_refused() {
    let run = replay(&trained_at(Some(100_000)), sensor(), TICKS);
    let fault = Error::Rate {
        model_millihertz: 100_000,
        loop_hz: 120,
    };
    assert_eq!(run.fault, Some(fault));
    assert_safe(&run, 0x0202);
    assert_eq!(
        fault.to_string(),
        "model trained at 100 Hz, the loop runs at 120 Hz: the phase velocity is per sample"
    );
    let fraction = Error::Rate {
        model_millihertz: 29_970,
        loop_hz: 60,
    };
    assert!(fraction
        .to_string()
        .starts_with("model trained at 29.97 Hz,"));
    // Within 1 % (119.5 or 121 Hz at 120), or a file that does not say its rate: taken.
    for rate in [Some(120_000), Some(119_500), Some(121_000), None] {
        let run = replay(&trained_at(rate), sensor(), TICKS);
        assert_eq!(run.fault, None, "{rate:?}");
        assert_eq!(run.counters.commands, TICKS, "{rate:?}");
    }
    for rate in [Some(118_000), Some(122_000), Some(240_000)] {
        let run = replay(&trained_at(rate), sensor(), TICKS);
        assert_eq!(run.code, 0x0202, "{rate:?}");
    }
}
