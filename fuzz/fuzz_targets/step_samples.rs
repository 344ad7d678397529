//! Arbitrary sample sequences through valid filters: `step(Some(..))`, `step(None)` and
//! `step_partial`, with values that include NaN, ±Inf, subnormals, ±1e38 and f32::MAX.
//!
//! Checked after every call:
//! * an `Ok` output has a finite phase, phase variance and phase velocity, and a finite fused mean
//!   and variance (variance ≥ 0);
//! * the ensemble is finite after every call, `Ok` or `Err`;
//! * `SampleLength` / `NonFinite` errors leave the ensemble bit for bit untouched, and a non-finite
//!   present value always gives `NonFinite`.
//!
//! Input format: byte 0 picks the filter (see [`build`]); then a list of operations, each an
//! opcode byte followed by its operands. A value is a tag byte and, for some tags, more bytes
//! (see [`Input::value`]), so the special values are one byte away for the mutator.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_core::{
    Basis, Error, Filter, Fusion, Layout, Noise, Output, Params, Pcg32, Role, Space, Status,
};

static MODEL: &[u8] = include_bytes!("../../board/assets/model.tdm");

type Vecs = (Vec<f32>, Vec<f32>, Vec<f32>);
type F = Filter<f32, Vecs, Pcg32>;

/// Most operations run on one input (keeps every input fast).
const MAX_OPS: usize = 512;

fn space(role: Role, dofs: u16, count: u16, width: f32) -> Space<f32> {
    Space {
        role,
        dofs,
        basis: Basis::new(count, width),
    }
}

/// A filter over `spaces` with a deterministic, spread-out ensemble.
fn small(
    spaces: &[Space<f32>],
    lmo_order: u8,
    e: usize,
    r: &[f32],
    noise: Noise<f32>,
    gate: Option<f32>,
    fusion: Fusion,
    relaxation: Option<f32>,
) -> F {
    let layout = Layout {
        spaces: heapless::Vec::from_slice(spaces).expect("spaces"),
        lmo_order,
    };
    let (n, m) = (layout.state_len(), layout.observed_len());
    let mut ensemble = vec![0.0f32; e * n];
    for (j, x) in ensemble.chunks_exact_mut(n).enumerate() {
        x[0] = 0.02 * j as f32;
        x[1] = 0.01 + 0.001 * j as f32;
        for (k, w) in x[2..].iter_mut().enumerate() {
            // Distinct per member and per entry, in [-1, 1].
            *w = (((j * 7 + k * 13) % 41) as f32 / 20.0) - 1.0;
        }
    }
    let params = Params {
        layout,
        members: e as u16,
        measurement_variance: heapless::Vec::from_slice(r).expect("r"),
        noise,
        phase_velocity_min: 0.001,
        phase_velocity_max: 0.05,
        gate,
        fusion,
        seed: 7,
        rate_millihertz: Some(120_000),
        relaxation,
    };
    Filter::new(params, (ensemble, vec![0.0; e * m], vec![0.0; m * n])).expect("valid filter")
}

/// The filters under test.
fn build(which: u8) -> F {
    match which % 5 {
        // The board's model: ur5 layout, N 158, E 45, M 3, LMO order 2, diagonal fusion.
        0 => {
            let (n, e, m) = (158, 45, 3);
            Filter::from_model(
                MODEL,
                (vec![0.0; n * e], vec![0.0; e * m], vec![0.0; m * n]),
            )
            .expect("board/assets/model.tdm decodes")
        }
        // lib.rs's doc example: one observed dof, one joint, no LMO.
        1 => small(
            &[
                space(Role::Observed, 1, 4, 0.05),
                space(Role::Joint, 1, 4, 0.05),
            ],
            0,
            8,
            &[1e-4],
            Noise {
                phase: 0.0,
                phase_velocity: 1e-4,
                lmo: 0.0,
            },
            None,
            Fusion::Diagonal,
            None,
        ),
        // LMO of order 2, full fusion, a gate, every noise on, a relaxation.
        2 => small(
            &[
                space(Role::Observed, 2, 6, 0.02),
                space(Role::Task, 2, 5, 0.03),
                space(Role::Joint, 3, 5, 0.04),
            ],
            2,
            6,
            &[1e-4, 1e-3],
            Noise {
                phase: 1e-3,
                phase_velocity: 1e-4,
                lmo: 1e-3,
            },
            Some(25.0),
            Fusion::Full,
            Some(0.5),
        ),
        // Two observed spaces, a normalised basis, an `Other` space, diagonal fusion with LMO,
        // a relaxation that keeps every deviation (α = 1).
        3 => {
            let mut observed = space(Role::Observed, 2, 8, 0.01);
            observed.basis.normalized = true;
            observed.basis.start = -0.1;
            observed.basis.end = 1.1;
            small(
                &[
                    observed,
                    space(Role::Observed, 1, 3, 0.1),
                    space(Role::Other, 1, 2, 0.2),
                    space(Role::Task, 1, 4, 0.05),
                    space(Role::Joint, 2, 4, 0.05),
                ],
                1,
                4,
                &[1e-6, 1e-2, 1e-5],
                Noise {
                    phase: 0.0,
                    phase_velocity: 1e-3,
                    lmo: 1e-4,
                },
                None,
                Fusion::Diagonal,
                Some(1.0),
            )
        }
        // The smallest: two members, one basis function, a tight gate.
        _ => small(
            &[
                space(Role::Observed, 1, 1, 0.5),
                space(Role::Joint, 1, 1, 0.5),
            ],
            0,
            2,
            &[1e-3],
            Noise {
                phase: 0.0,
                phase_velocity: 0.0,
                lmo: 0.0,
            },
            Some(1.0),
            Fusion::Full,
            None,
        ),
    }
}

struct Input<'a> {
    bytes: &'a [u8],
}

impl Input<'_> {
    fn byte(&mut self) -> Option<u8> {
        let (&b, rest) = self.bytes.split_first()?;
        self.bytes = rest;
        Some(b)
    }

    fn raw_f32(&mut self) -> f32 {
        let mut b = [0u8; 4];
        for v in &mut b {
            *v = self.byte().unwrap_or(0);
        }
        f32::from_le_bytes(b)
    }

    /// One sample value. Tag (low 4 bits) → value; the high bits pick the sign where useful.
    fn value(&mut self) -> f32 {
        let tag = self.byte().unwrap_or(0);
        let sign = if tag & 0x80 != 0 { -1.0 } else { 1.0 };
        match tag & 0x0f {
            0 => self.raw_f32(),
            1 => f32::NAN,
            2 => f32::INFINITY,
            3 => f32::NEG_INFINITY,
            // Subnormals, from the smallest up.
            4 => sign * f32::from_bits(u32::from(self.byte().unwrap_or(0)) + 1),
            5 => sign * 1e38,
            6 => sign * f32::MAX,
            7 => sign * f32::MIN_POSITIVE,
            // A magnitude of 10^k, k in -45 ..= 38.
            8 => sign * 10f32.powi(i32::from(self.byte().unwrap_or(0) % 84) - 45),
            9 => 0.0 * sign,
            // Plausible positions: [-2, 2) in steps of 1/64.
            _ => (f32::from(self.byte().unwrap_or(0)) - 128.0) / 64.0,
        }
    }

    fn values(&mut self, len: usize) -> Vec<f32> {
        (0..len).map(|_| self.value()).collect()
    }

    fn mask(&mut self, m: usize) -> Vec<bool> {
        let bits = u16::from_le_bytes([self.byte().unwrap_or(0), self.byte().unwrap_or(0)]);
        (0..m).map(|d| bits & (1 << d) != 0).collect()
    }
}

fn check_output(out: &Output<f32>, what: &str) {
    assert!(out.phase.is_finite(), "{what}: phase {}", out.phase);
    assert!(
        out.phase_var.is_finite() && out.phase_var >= 0.0,
        "{what}: phase_var {}",
        out.phase_var
    );
    assert!(
        out.phase_velocity.is_finite(),
        "{what}: phase_velocity {}",
        out.phase_velocity
    );
    for (d, (&mean, &var)) in out.fused.mean().iter().zip(out.fused.var()).enumerate() {
        assert!(mean.is_finite(), "{what}: fused mean[{d}] {mean}");
        assert!(
            var.is_finite() && var >= 0.0,
            "{what}: fused var[{d}] {var}"
        );
    }
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input { bytes: data };
    let Some(which) = input.byte() else {
        return;
    };
    let mut filter = build(which);
    let m = filter.observed_len();
    for _ in 0..MAX_OPS {
        let Some(op) = input.byte() else {
            break;
        };
        let before = filter.ensemble().to_vec();
        let (what, result, expect_nonfinite, wrong_len) = match op % 4 {
            0 => {
                let v = input.values(m);
                let bad = v.iter().any(|x| !x.is_finite());
                ("step(Some)", filter.step(Some(&v)), bad, false)
            }
            1 => ("step(None)", filter.step(None), false, false),
            2 => {
                let v = input.values(m);
                let present = input.mask(m);
                let bad = v.iter().zip(&present).any(|(x, &p)| p && !x.is_finite());
                let r = filter.step_partial(&v, &present);
                if let Ok(out) = &r {
                    if !present.contains(&true) {
                        assert_eq!(out.status, Status::Missing, "empty mask");
                    }
                }
                ("step_partial", r, bad, false)
            }
            _ => {
                // A sample of the wrong length (0 ..= M + 2 values, never M).
                let len = usize::from(input.byte().unwrap_or(0)) % (m + 3);
                let len = if len == m { m + 1 } else { len };
                let v = input.values(len);
                ("step(wrong length)", filter.step(Some(&v)), false, true)
            }
        };
        let after = filter.ensemble();
        match &result {
            Ok(out) => {
                assert!(
                    !expect_nonfinite && !wrong_len,
                    "{what}: Ok for a bad sample"
                );
                if what == "step(None)" {
                    assert_eq!(out.status, Status::Missing);
                }
                check_output(out, what);
            }
            Err(Error::SampleLength { .. }) => {
                assert!(wrong_len, "{what}: SampleLength for a sample of length M");
                assert!(
                    same_bits(&before, after),
                    "{what}: SampleLength changed the state"
                );
            }
            Err(Error::NonFinite { .. }) => {
                assert!(expect_nonfinite, "{what}: NonFinite for a finite sample");
                assert!(
                    same_bits(&before, after),
                    "{what}: NonFinite changed the state"
                );
            }
            Err(e) => {
                assert!(!wrong_len, "{what}: {e:?} instead of SampleLength");
                assert!(!expect_nonfinite, "{what}: {e:?} instead of NonFinite");
                assert!(
                    matches!(
                        e,
                        Error::NotPositiveDefinite | Error::Collapsed | Error::Overflow
                    ),
                    "{what}: unexpected error {e:?}"
                );
            }
        }
        if let Some(i) = after.iter().position(|v| !v.is_finite()) {
            panic!(
                "{what} -> {:?}: ensemble value {i} is {}",
                result.map(|o| o.status),
                after[i]
            );
        }
    }
});
