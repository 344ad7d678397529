//! The shipped board image (`board/`): the sizes it is built with, and whether it takes a model
//! as is or what to change (for `tandem inspect`). The constants repeat `board/src/size.rs`
//! (which the image and `make_assets` read) and `board/memory.x`; `tests/inspect.rs` checks
//! that they agree.

/// State length N of the image's `Storage<f32, N, E, M>` (the `ur5` size).
pub const N: usize = 158;
/// Ensemble size E of the image's storage.
pub const E: usize = 45;
/// Observed dofs M of the image's storage.
pub const M: usize = 3;
/// Joints the image commands (`JOINTS`): the firmware refuses a model whose joint space has
/// another number of dofs, or that has none.
pub const JOINTS: usize = 6;
/// Rate of the image's loop in Hz (`RATE_HZ`): one filter step per tick, so a model's phase
/// velocity per sample holds only at the rate it was trained at.
pub const RATE_HZ: f64 = 120.0;
/// RAM of the board (`memory.x`: 128 KiB).
pub const RAM_BYTES: usize = 128 * 1024;
/// The image's RAM besides the filter storage and the replay's record `TANDEM_OUTPUT`, roughly:
/// stack and other statics, 37,352 B − 30,876 B as `board/size.sh` measured the shipped image
/// (RAM without `TANDEM_OUTPUT`, with the stack's high-water mark).
pub const OTHER_RAM_BYTES: usize = 6_476;

/// The largest filter step of the shipped image at the `ur5` size, in instructions, as
/// `board/size.sh --deny-over-budget` measured it: diagonal fusion (the shipped assets) and
/// `fusion = "full"` (`make_assets --fusion full`'s synthetic model, `board/size.sh --assets`;
/// board/README.md). Session 16 (the relaxation's branch in the update): 259,096 and 432,244,
/// from 257,876 and 431,329; with `[filter] relaxation` 262,904.
///
/// This and the other measured figures here (`OTHER_RAM_BYTES`, the two stacks) are checked
/// against the emulated image in CI: `board/size.sh --check-figures diagonal|full` fails when
/// one is more than 2 % off. CI checks the full-fusion figures on the synthetic model, whose
/// largest step (431,025 in session 12) was within 0.1 % of a trained model's (431,329), and
/// the diagonal figures once more on `make_assets --relaxation 0.5`'s.
pub const STEP_INSTRUCTIONS: (usize, usize) = (259_096, 432_244);
/// The budget the image is held to per step (issue 7): a quarter of a 120 Hz tick at 168 MHz.
pub const STEP_BUDGET: usize = 300_000;
/// The stack high-water mark of the full fusion at the `ur5` size, bytes.
pub const FULL_FUSION_STACK_BYTES: usize = 11_636;
/// The same for the diagonal fusion (part of [`OTHER_RAM_BYTES`]).
pub const DIAGONAL_STACK_BYTES: usize = 6_400;

/// `n` with a comma between each group of three digits: 439,735.
fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Bytes of `Storage<T, n, e, m>` for a scalar of `scalar_bytes`: the ensemble (e·n), the
/// innovations (e·m) and the gain (m·n).
pub fn storage_bytes(scalar_bytes: usize, n: usize, e: usize, m: usize) -> usize {
    (e * n + e * m + m * n) * scalar_bytes
}

/// What of a model the shipped image depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Needs {
    /// Bytes of the model's scalar: 4 (f32) or 8 (f64).
    pub scalar_bytes: usize,
    /// State length N.
    pub n: usize,
    /// Ensemble size E.
    pub e: usize,
    /// Observed dofs M.
    pub m: usize,
    /// Dofs of the joint space, `None` without one.
    pub joints: Option<usize>,
    /// Sample rate of the training demos, `None` when the file does not say.
    pub rate_hz: Option<f64>,
    /// Whether the model asks for the full-covariance fusion (`fusion = "full"`).
    pub full_fusion: bool,
}

/// Whether the shipped image takes the model as is: `Ok` with the line saying so, or `Err`
/// with the line saying it does not and one line per thing to change.
pub fn verdict(needs: &Needs) -> Result<String, (String, Vec<String>)> {
    let shipped = format!(
        "Storage<f32, {N}, {E}, {M}> ({} bytes of RAM), {JOINTS} joints, {RATE_HZ} Hz \
         (board/src/size.rs)",
        storage_bytes(4, N, E, M)
    );
    let mut changes = Vec::new();
    if needs.scalar_bytes != 4 {
        changes.push(format!(
            "f{}: the board runs f32 models only; retrain with scalar = \"f32\"",
            needs.scalar_bytes * 8
        ));
    }
    let sizes: Vec<String> = [("N", needs.n, N), ("E", needs.e, E), ("M", needs.m, M)]
        .iter()
        .filter(|(_, found, built)| found != built)
        .map(|(name, found, _)| format!("{name} = {found}"))
        .collect();
    if !sizes.is_empty() {
        let storage = storage_bytes(4, needs.n, needs.e, needs.m);
        let deeper = if needs.full_fusion {
            FULL_FUSION_STACK_BYTES - DIAGONAL_STACK_BYTES
        } else {
            0
        };
        let total = storage + OTHER_RAM_BYTES + deeper;
        let kib = |bytes: usize| bytes as f64 / 1024.0;
        let joints = needs.joints.unwrap_or(JOINTS).max(1);
        let room = if total <= RAM_BYTES {
            // The replay image also keeps every fused command (TANDEM_OUTPUT) in RAM.
            format!(
                "of the board's {} KiB (the replay image's record of the commands, {} B a \
                 sample, then has room for about {} samples of its recording)",
                RAM_BYTES / 1024,
                4 * joints,
                (RAM_BYTES - total) / (4 * joints)
            )
        } else {
            // The largest E whose storage fits with the rest of the image, and what it leaves
            // the replay image's record of the commands.
            let fixed = OTHER_RAM_BYTES + deeper + 4 * needs.m * needs.n;
            let largest = RAM_BYTES.saturating_sub(fixed) / (4 * (needs.n + needs.m));
            if largest < 2 {
                format!(
                    "more than the board's {} KiB even at the fewest members (2): N = {} is too \
                     long a state for it; train fewer basis functions or spaces",
                    RAM_BYTES / 1024,
                    needs.n
                )
            } else {
                let left = RAM_BYTES - fixed - 4 * largest * (needs.n + needs.m);
                format!(
                    "more than the board's {} KiB: train fewer members (`ensemble`: at most \
                     {largest} fit at this N, leaving the replay image room for about {} \
                     recorded samples) or basis functions",
                    RAM_BYTES / 1024,
                    left / (4 * joints)
                )
            }
        };
        let recording = if needs.m == M {
            String::new()
        } else {
            format!(
                " and a recording of {} value{} per sample",
                needs.m,
                if needs.m == 1 { "" } else { "s" }
            )
        };
        changes.push(format!(
            "{} (the image: N = {N}, E = {E}, M = {M}): rebuild board/ with {} in \
             board/src/size.rs{recording}; Storage<f32, {}, {}, {}> then takes {storage} bytes \
             ({:.1} KiB) of RAM, about {:.0} KiB with the rest of the image, {room}",
            sizes.join(", "),
            sizes.join(", "),
            needs.n,
            needs.e,
            needs.m,
            kib(storage),
            kib(total),
        ));
    }
    match needs.joints {
        None => changes.push(format!(
            "no joint space: the firmware sends the fused joint command and refuses a model \
             without one (the image commands {JOINTS} joints)"
        )),
        Some(j) if j != JOINTS => changes.push(format!(
            "{j} joint{}: rebuild board/ with JOINTS = {j} in board/src/size.rs (the image \
             commands {JOINTS})",
            if j == 1 { "" } else { "s" }
        )),
        Some(_) => {}
    }
    // The firmware's own rule (`tandem_firmware_sim::rate_fits`), on the rate in millihertz
    // (a rate past u32, such as 1e300 in a file written before rate_hz was bounded, saturates).
    let fits = |rate: f64, loop_hz: f64| {
        tandem_firmware_sim::rate_fits((rate * 1000.0).round() as u32, loop_hz as u32)
    };
    match needs.rate_hz {
        Some(rate) if !fits(rate, RATE_HZ) => {
            // RATE_HZ is a u32 in board/src/size.rs: the nearest whole Hz, if the firmware
            // takes the model at it (29.97 Hz at 30); not for a rate such as 1e300.
            let whole = rate.round();
            let shown = crate::error::compact(rate);
            if (1.0..=1e6).contains(&whole) && fits(rate, whole) {
                changes.push(format!(
                    "trained at {shown} Hz: the image's loop steps the filter at {RATE_HZ} Hz; \
                     rebuild board/ with RATE_HZ = {whole} in board/src/size.rs, or train on \
                     {RATE_HZ} Hz demos"
                ));
            } else {
                changes.push(format!(
                    "trained at {shown} Hz: the image's loop steps the filter at {RATE_HZ} Hz, \
                     and its RATE_HZ (board/src/size.rs) is a whole number of Hz; train on demos \
                     at such a rate"
                ));
            }
        }
        Some(_) | None => {}
    }
    // What the full fusion costs there, for a model that asks for it.
    let cost = needs.full_fusion.then(|| {
        let (diagonal, full) = STEP_INSTRUCTIONS;
        format!(
            "a step takes about {} instructions there ({:.1} ms at 168 MHz and 1.3 cycles an \
             instruction), over the {} budget the image is held to (diagonal: {}), and {} KiB \
             of stack",
            thousands(full),
            full as f64 * 1.3 / 168e3,
            thousands(STEP_BUDGET),
            thousands(diagonal),
            FULL_FUSION_STACK_BYTES / 1024
        )
    });
    if changes.is_empty() {
        let rate = if needs.rate_hz.is_none() {
            format!(", if it was trained on {RATE_HZ} Hz demos (the file does not say its rate)")
        } else {
            String::new()
        };
        let cost = cost.map_or_else(String::new, |c| format!("; but with fusion = \"full\" {c}"));
        Ok(format!(
            "the shipped image takes this model as is{rate}: {shipped}; copy it to \
             board/assets/model.tdm and build (the emulated check also wants its expected.f32: \
             board/README.md, Other assets){cost}"
        ))
    } else {
        if let Some(cost) = cost {
            changes.push(format!(
                "fusion = \"full\": {cost} (at the ur5 size); fusion = \"diagonal\" fits the \
                 budget"
            ));
        }
        Err((
            format!("the shipped image cannot take this model; it is built for {shipped}:"),
            changes,
        ))
    }
}
