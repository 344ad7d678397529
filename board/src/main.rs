//! The tandem firmware image for a Cortex-M4F (`thumbv7em-none-eabihf`, STM32F4-class memory
//! map): from reset it decodes the model in flash into static storage, replays the recording in
//! flash through the firmware loop of `tandem-firmware-sim` at RATE_HZ (`size.rs`: 120 Hz) of
//! virtual time, writes every fused joint command into `TANDEM_OUTPUT`, and stops at a `bkpt`.
//! README.md lists the symbols an emulator or debugger reads.
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m_rt::entry;
use static_cell::ConstStaticCell;
use tandem_core::{Estimate, Storage};
use tandem_firmware_sim::{
    replay::{ManualClock, ReplaySensor, Rows},
    Actuator, ActuatorError, Config, Devices, Firmware,
};

mod size;
use size::{E, JOINTS, M, N, RATE_HZ};

/// Capacity of the sample queue.
const Q: usize = 4;

// From `assets/`, or the folder `TANDEM_BOARD_ASSETS` names at build time (build.rs).
static MODEL: &[u8] = include_bytes!(concat!(env!("TANDEM_BOARD_ASSETS_DIR"), "/model.tdm"));
static RECORDING: &[u8; RECORDING_BYTES] =
    include_bytes!(concat!(env!("TANDEM_BOARD_ASSETS_DIR"), "/recording.f32"));
const RECORDING_BYTES: usize =
    include_bytes!(concat!(env!("TANDEM_BOARD_ASSETS_DIR"), "/recording.f32")).len();
/// One tick per recorded sample.
const TICKS: usize = RECORDING_BYTES / (4 * M);

/// `TANDEM_STATUS` values.
const RUNNING: u32 = 0;
const DONE: u32 = 1;
const SAFE_STATE: u32 = 2;
const PANICKED: u32 = 3;
/// What cortex-m-rt's `paint-stack` writes over the stack at reset.
const STACK_PAINT: u32 = 0xcccc_cccc;

/// The 30 KB of filter storage: all zeros, so it lands in `.bss` and is never copied through the
/// stack.
static STORAGE: ConstStaticCell<Storage<f32, N, E, M>> = ConstStaticCell::new(Storage::new());

// The statics below are read by an emulator or a debugger by symbol name: unmangled, each an
// `AtomicU32` (same layout as `u32`) so the image writes them without `unsafe`.

/// The fused joint commands, `JOINTS` f32 bit patterns a tick, in tick order.
#[allow(unsafe_code)] // `no_mangle` only fixes the symbol name; the static is plain data.
#[no_mangle]
static TANDEM_OUTPUT: [AtomicU32; TICKS * JOINTS] = [const { AtomicU32::new(0) }; TICKS * JOINTS];
/// How many values of `TANDEM_OUTPUT` were written.
#[allow(unsafe_code)] // as above
#[no_mangle]
static TANDEM_OUTPUT_LEN: AtomicU32 = AtomicU32::new(0);
/// 0 running, 1 done, 2 done in the safe state (model refused), 3 panicked.
#[allow(unsafe_code)] // as above
#[no_mangle]
static TANDEM_STATUS: AtomicU32 = AtomicU32::new(RUNNING);
/// `tandem_firmware_sim::Error::code` of a refused model, 0 when it ran.
#[allow(unsafe_code)] // as above
#[no_mangle]
static TANDEM_FAULT: AtomicU32 = AtomicU32::new(0);
/// `tandem_firmware_sim::Counters::to_words` at the end of the replay.
#[allow(unsafe_code)] // as above
#[no_mangle]
static TANDEM_COUNTERS: [AtomicU32; 14] = [const { AtomicU32::new(0) }; 14];
/// Bytes of stack ever used (from the top of RAM down to the lowest unpainted word).
#[allow(unsafe_code)] // as above
#[no_mangle]
static TANDEM_STACK_USED: AtomicU32 = AtomicU32::new(0);

/// The robot arm of this image: the commands go to `TANDEM_OUTPUT`.
struct OutputActuator {
    written: usize,
}

impl Actuator for OutputActuator {
    const JOINTS: usize = JOINTS;

    fn command(&mut self, command: &Estimate<f32>) -> Result<(), ActuatorError> {
        for (slot, v) in TANDEM_OUTPUT.iter().skip(self.written).zip(command.mean()) {
            slot.store(v.to_bits(), Ordering::Relaxed);
            self.written += 1;
        }
        TANDEM_OUTPUT_LEN.store(self.written as u32, Ordering::Relaxed);
        Ok(())
    }

    fn stop(&mut self) -> Result<(), ActuatorError> {
        Ok(())
    }
}

#[entry]
fn main() -> ! {
    let Some(storage) = STORAGE.try_take() else {
        halt(SAFE_STATE)
    };
    let mut devices = Devices {
        clock: ManualClock::new(),
        sensor: ReplaySensor::<M>::new(Rows::LittleEndian(RECORDING), RATE_HZ),
        actuator: OutputActuator { written: 0 },
        log: (),
    };
    // The loop at the recording's rate: the firmware refuses a model trained at another.
    let config = Config {
        rate_hz: RATE_HZ,
        ..Config::DEFAULT
    };
    let mut firmware: Firmware<N, E, M, Q> = Firmware::boot(MODEL, storage, config, &mut devices);
    firmware.run(&mut devices, TICKS as u32);
    for (slot, v) in TANDEM_COUNTERS.iter().zip(firmware.counters().to_words()) {
        slot.store(v, Ordering::Relaxed);
    }
    TANDEM_FAULT.store(u32::from(firmware.fault_code()), Ordering::Relaxed);
    halt(if firmware.fault().is_some() {
        SAFE_STATE
    } else {
        DONE
    })
}

/// Records the stack high-water mark and the status, then stops at a breakpoint for good.
fn halt(status: u32) -> ! {
    TANDEM_STACK_USED.store(stack_used(), Ordering::Relaxed);
    TANDEM_STATUS.store(status, Ordering::SeqCst);
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Bytes between the top of the stack and its lowest word that no longer holds the paint.
#[allow(unsafe_code)]
fn stack_used() -> u32 {
    extern "C" {
        // Bounds of the stack from cortex-m-rt's link.x: `_stack_start` is its top (the end of
        // RAM), `_stack_end` its lowest address (the end of `.bss`/`.uninit`).
        static _stack_start: u32;
        static _stack_end: u32;
    }
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let mut p = core::ptr::addr_of!(_stack_end) as usize;
    while p < top {
        // SAFETY: `p` is word-aligned (link.x asserts both bounds are) and inside the stack
        // region of RAM, which is always readable; the volatile read keeps the scan from being
        // reasoned about as ordinary memory the program owns.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != STACK_PAINT {
            break;
        }
        p += 4;
    }
    (top - p) as u32
}

/// Any panic stops the image with status 3. An image that cannot panic links none of this: the
/// size script lists panic symbols (`size.sh --deny-panics` fails on any).
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    TANDEM_STATUS.store(PANICKED, Ordering::SeqCst);
    loop {
        cortex_m::asm::bkpt();
    }
}
