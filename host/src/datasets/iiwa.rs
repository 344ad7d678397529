//! KUKA iiwa7 ball hitting (the paper's §6.4): a person throws a ball from varied distances and
//! angles; the robot swings a racket (held at its flange) to meet the ball at the hit point and
//! follows through.
//!
//! Ball (metres, seconds, the robot's base frame, z up, the thrower towards +x):
//!
//! - hit point h uniform in x ∈ [0.70, 0.78], y ∈ [−0.05, 0.15], z ∈ [0.20, 0.45];
//! - release point at horizontal distance U(2.5, 4.0) from h, at azimuth U(−25°, 25°) about +x,
//!   height U(0.6, 1.2) above the base; flight time to h t_f ~ U(0.75, 1.10), which fixes the
//!   release velocity of the parabola under g = 9.81 m/s² (about 4–7 m/s);
//! - at t_f the ball bounces off the moving racket plane with restitution 0.8 and flies on under
//!   gravity, back towards the thrower, during the follow-through;
//! - observed with noise N(0, 0.003²) per axis; the racket and joint columns are noiseless.
//!
//! Racket (the flange frame; its z axis is the racket normal):
//!
//! - normal at the hit: the mirror normal that would send the ball straight back to the
//!   thrower's hand, turned by N(0, 0.05²) rad per axis; the racket's x axis points as far down
//!   as it can, rolled about the normal by N(0, 0.15²) rad;
//! - the stroke is a straight line at U(0.9, 1.2) rad to the normal's horizontal direction,
//!   coming in from the robot's right (−y) like a forehand, pitched down by 1 rad per metre the
//!   hit point lies above 0.35 m (at most ±0.3 rad, plus N(0, 0.05²)): higher balls get a
//!   downward stroke;
//! - the racket waits at a ready pose (`READY` ± 0.03 m per axis; orientation a quarter turn
//!   about y, normal forward, turned by N(0, 0.1²) rad per axis), starts after a reaction time
//!   U(0.05, 0.12) s and moves by minimum jerk to the back-swing point U(0.12, 0.20) m before h
//!   along the stroke, turning to the hit orientation; one minimum-jerk stroke then starts
//!   U(0.30, 0.40) s before t_f, passes h exactly at t_f, and stops U(0.12, 0.20) s after it;
//!   peak racket speeds are about 0.5–1.6 m/s;
//! - the pose columns are the position and the rotation vector (axis × angle, radians) of the
//!   commanded flange pose; its rotation stays within about 2 rad of the base's, away from the
//!   half turn where a rotation vector jumps.
//!
//! A demo lasts t_f plus the follow-through, 0.87–1.30 s (105..157 samples at 120 Hz). The
//! joints come from [`inverse_dls`] (tolerance 1e-9 m, 1e-9 rad) with a null-space preference
//! for `POSTURE`, seeded at each sample with the previous sample's solution, so the trajectory is
//! continuous and each solve takes a few iterations (typically 3–12). A throw is redrawn if the solver fails, a
//! joint moves more than `MAX_JOINT_STEP` in one sample, or a joint leaves the iiwa7's limits
//! less 5°.

use super::{
    motion::{minimum_jerk, minimum_jerk_rate, sample_count},
    random::Sampler,
    Spec,
};
use crate::{
    kinematics::{iiwa7, inverse_dls, Arm},
    Demo,
};
use core::f64::consts::FRAC_PI_2;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Column names, in order.
pub(crate) const COLUMNS: [&str; 16] = [
    "ball_x",
    "ball_y",
    "ball_z",
    "racket_x",
    "racket_y",
    "racket_z",
    "racket_rx",
    "racket_ry",
    "racket_rz",
    "q1",
    "q2",
    "q3",
    "q4",
    "q5",
    "q6",
    "q7",
];
/// Each column's unit: positions in metres, the racket's rotation vector and the joint angles
/// in radians.
pub(crate) const UNITS: [&str; 16] = [
    "m", "m", "m", "m", "m", "m", "rad", "rad", "rad", "rad", "rad", "rad", "rad", "rad", "rad",
    "rad",
];
/// Sample rate, Hz (the paper's motion capture).
pub(crate) const RATE_HZ: f64 = 120.0;
/// Standard deviation of the noise on each ball coordinate, metres.
pub(crate) const BALL_NOISE_STD: f64 = 0.003;
/// Gravity, m/s².
const GRAVITY: f64 = 9.81;
/// Ball–racket coefficient of restitution.
const RESTITUTION: f64 = 0.8;
/// Centre of the ready position, metres.
pub(crate) const READY: [f64; 3] = [0.66, -0.15, 0.35];
/// The joint posture the redundancy resolution prefers, radians.
pub(crate) const POSTURE: [f64; 7] = [-0.4, 0.7, 0.0, -1.6, -0.5, -0.9, 0.3];
/// Largest change of any joint between consecutive samples, radians (7.2 rad/s at 120 Hz).
pub(crate) const MAX_JOINT_STEP: f64 = 0.06;
/// The iiwa7's joint limits, radians (±170°, ±120°, ±170°, ±120°, ±170°, ±120°, ±175°), less a
/// 5° margin.
pub(crate) const JOINT_LIMITS: [f64; 7] = [2.88, 2.01, 2.88, 2.01, 2.88, 2.01, 2.97];

pub(super) const SPEC: Spec = Spec {
    name: "iiwa",
    columns: &COLUMNS,
    units: &UNITS,
    demos: 140,
    train_fraction: (6, 7),
    rate_hz: RATE_HZ,
    demo,
};

/// Distinguishes this dataset's random streams from the others'.
const STREAM: u64 = 3;
/// Throws drawn per demo before giving up; nearly every draw is accepted.
const MAX_DRAWS: usize = 1000;

/// Hit point ranges (lowest, highest corner), metres.
const HIT: ([f64; 3], [f64; 3]) = ([0.70, -0.05, 0.20], [0.78, 0.15, 0.45]);
/// Horizontal throwing distance from the hit point, metres.
const THROW_DISTANCE: (f64, f64) = (2.5, 4.0);
/// Largest throwing azimuth either side of +x, radians (25°).
const THROW_AZIMUTH: f64 = 25f64.to_radians();
/// Release height, metres above the base.
const RELEASE_HEIGHT: (f64, f64) = (0.6, 1.2);
/// Flight time from release to the hit, seconds.
const FLIGHT: (f64, f64) = (0.75, 1.10);
/// The hit point's height at which the stroke is level, metres; higher balls are hit downward.
const LEVEL_HEIGHT: f64 = 0.35;
/// Stroke pitch per metre of hit height above `LEVEL_HEIGHT`, radians per metre, and its bound.
const PITCH_PER_METRE: f64 = 1.0;
const MAX_PITCH: f64 = 0.3;
/// Angle between the stroke and the racket normal's horizontal direction, radians: the racket
/// sweeps in from −y.
const SWEEP: (f64, f64) = (0.9, 1.2);
/// Back-swing distance behind the hit point along the stroke, metres.
const BACK_SWING: (f64, f64) = (0.12, 0.20);
/// Stroke time before and after the hit, seconds.
const BEFORE_HIT: (f64, f64) = (0.30, 0.40);
const AFTER_HIT: (f64, f64) = (0.12, 0.20);
/// Time from release until the racket starts to move, seconds.
const REACTION: (f64, f64) = (0.05, 0.12);

/// One throw and the swing that answers it.
#[derive(Clone, Debug)]
struct Throw {
    release: Vector3<f64>,
    velocity: Vector3<f64>,
    /// Time of the hit, s.
    flight: f64,
    rebound: Vector3<f64>,
    ready: Isometry3<f64>,
    /// Start of the move to the back-swing point, s.
    react: f64,
    back: Vector3<f64>,
    /// Start of the stroke, s.
    stroke_start: f64,
    stroke_duration: f64,
    /// Stroke displacement from the back-swing point to where it stops, metres.
    stroke: Vector3<f64>,
    hit_rotation: UnitQuaternion<f64>,
    samples: usize,
}

/// The hit orientation for racket normal `u` rolled by `roll`: z axis along u, x axis as far
/// down as it can point.
fn hit_rotation(u: &Vector3<f64>, roll: f64) -> UnitQuaternion<f64> {
    let x = (-Vector3::z() + u * u.z).normalize();
    let y = u.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, *u]));
    UnitQuaternion::from_scaled_axis(u * roll) * UnitQuaternion::from_rotation_matrix(&r)
}

impl Throw {
    fn draw(s: &mut Sampler) -> Self {
        let range = |s: &mut Sampler, r: (f64, f64)| s.uniform(r.0, r.1);
        let hit = Vector3::from_fn(|i, _| s.uniform(HIT.0[i], HIT.1[i]));
        let distance = range(s, THROW_DISTANCE);
        let azimuth = s.uniform(-THROW_AZIMUTH, THROW_AZIMUTH);
        let release = Vector3::new(
            hit.x + distance * azimuth.cos(),
            hit.y + distance * azimuth.sin(),
            range(s, RELEASE_HEIGHT),
        );
        let flight = range(s, FLIGHT);
        // The parabola through `release` at 0 and `hit` at `flight`.
        let velocity = (hit - release) / flight + Vector3::z() * (0.5 * GRAVITY * flight);
        let incoming = velocity - Vector3::z() * (GRAVITY * flight);

        // Racket normal: the mirror normal that would send the ball straight back to the
        // thrower's hand, turned a little.
        let back_to_thrower = (release - hit).normalize() - incoming.normalize();
        let normal = UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| s.normal(0.05)))
            * back_to_thrower.normalize();
        let hit_rotation = hit_rotation(&normal, s.normal(0.15));
        // The stroke comes in from the robot's right (−y) at `sweep` to the normal's horizontal
        // direction, pitched down for high balls.
        let towards = Vector3::new(normal.x, normal.y, 0.0).normalize();
        let side = Vector3::z().cross(&towards);
        let sweep = range(s, SWEEP);
        let pitch = (-PITCH_PER_METRE * (hit.z - LEVEL_HEIGHT)).clamp(-MAX_PITCH, MAX_PITCH)
            + s.normal(0.05);
        let along =
            (towards * sweep.cos() + side * sweep.sin()) * pitch.cos() + Vector3::z() * pitch.sin();

        let ready_position = Vector3::from_fn(|i, _| READY[i] + s.uniform(-0.03, 0.03));
        let ready_turn = Vector3::from_fn(|_, _| s.normal(0.1));
        let ready = Isometry3::from_parts(
            Translation3::from(ready_position),
            UnitQuaternion::from_scaled_axis(ready_turn)
                * UnitQuaternion::from_scaled_axis(Vector3::y() * FRAC_PI_2),
        );
        let react = range(s, REACTION);
        let back_swing = range(s, BACK_SWING);
        let before = range(s, BEFORE_HIT);
        let after = range(s, AFTER_HIT);
        // One minimum-jerk stroke from the back-swing point that passes h at t_f: the share of
        // the stroke covered by then fixes its length.
        let stroke_duration = before + after;
        let stroke_length = back_swing / minimum_jerk(before / stroke_duration);
        let racket_velocity =
            along * (stroke_length * minimum_jerk_rate(before / stroke_duration) / stroke_duration);
        // Bounce off the moving racket plane: the normal part of the relative velocity reverses
        // and shrinks by the restitution.
        let relative = incoming - racket_velocity;
        let rebound = incoming - normal * ((1.0 + RESTITUTION) * relative.dot(&normal));
        Self {
            release,
            velocity,
            flight,
            rebound,
            ready,
            react,
            back: hit - along * back_swing,
            stroke_start: flight - before,
            stroke_duration,
            stroke: along * stroke_length,
            hit_rotation,
            samples: sample_count(flight + after, RATE_HZ),
        }
    }

    /// The ball's true position at time t.
    fn ball(&self, t: f64) -> Vector3<f64> {
        let fall = |dt: f64| Vector3::z() * (0.5 * GRAVITY * dt * dt);
        if t <= self.flight {
            self.release + self.velocity * t - fall(t)
        } else {
            let dt = t - self.flight;
            self.ball(self.flight) + self.rebound * dt - fall(dt)
        }
    }

    /// The commanded racket (flange) pose at time t.
    fn racket(&self, t: f64) -> Isometry3<f64> {
        if t < self.stroke_start {
            let p = minimum_jerk((t - self.react) / (self.stroke_start - self.react));
            let position = self.ready.translation.vector.lerp(&self.back, p);
            let rotation = self.ready.rotation.slerp(&self.hit_rotation, p);
            Isometry3::from_parts(Translation3::from(position), rotation)
        } else {
            let p = minimum_jerk((t - self.stroke_start) / self.stroke_duration);
            let position = self.back + self.stroke * p;
            Isometry3::from_parts(Translation3::from(position), self.hit_rotation)
        }
    }
}

/// The joint trajectory for the racket poses, warm-started sample to sample, or `None` if the
/// solver fails or a joint jumps.
fn follow(arm: &Arm, poses: &[Isometry3<f64>]) -> Option<Vec<Vec<f64>>> {
    let mut joints: Vec<Vec<f64>> = Vec::with_capacity(poses.len());
    for pose in poses {
        let seed = joints.last().map_or(&POSTURE[..], |q| &q[..]);
        let q = inverse_dls(arm, pose, seed, &POSTURE).ok()?;
        if q.iter().zip(JOINT_LIMITS).any(|(a, limit)| a.abs() > limit) {
            return None;
        }
        if let Some(prev) = joints.last() {
            if q.iter()
                .zip(prev)
                .any(|(a, b)| (a - b).abs() > MAX_JOINT_STEP)
            {
                return None;
            }
        }
        joints.push(q);
    }
    Some(joints)
}

fn demo(seed: u64, index: usize) -> Demo {
    let arm = iiwa7();
    let mut s = Sampler::for_demo(seed, STREAM, index);
    for _ in 0..MAX_DRAWS {
        let throw = Throw::draw(&mut s);
        let times: Vec<f64> = (0..throw.samples).map(|k| k as f64 / RATE_HZ).collect();
        let poses: Vec<Isometry3<f64>> = times.iter().map(|&t| throw.racket(t)).collect();
        let Some(joints) = follow(&arm, &poses) else {
            continue;
        };
        let samples = times
            .iter()
            .zip(&poses)
            .zip(&joints)
            .map(|((&t, pose), q)| {
                let mut row = Vec::with_capacity(COLUMNS.len());
                row.extend(throw.ball(t).iter().map(|v| v + s.normal(BALL_NOISE_STD)));
                row.extend(pose.translation.vector.iter());
                row.extend(pose.rotation.scaled_axis().iter());
                row.extend(q);
                row
            })
            .collect();
        return super::demo(SPEC.name, index, &COLUMNS, samples);
    }
    panic!("iiwa: no throw the arm can answer in {MAX_DRAWS} draws; the ranges are mis-set");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datasets::checks::assert_well_formed;
    use crate::{
        datasets::{generate_sized, Dataset},
        kinematics::{pose_error, DlsConfig},
    };
    use std::sync::OnceLock;

    /// FK against the racket columns: the solver's tolerance plus rounding, metres or radians.
    fn fk_tolerance() -> f64 {
        let c = DlsConfig::default();
        c.position_tolerance.max(c.rotation_tolerance) + 1e-12
    }
    /// Largest change of the racket's rotation vector between samples, radians.
    const MAX_ROTATION_STEP: f64 = 0.05;
    /// How close the racket comes to the observed ball: half a sample of ball travel (≤ 3 cm)
    /// plus noise.
    const MEET_DISTANCE: f64 = 0.05;

    /// Debug-mode solves are slow: the tests share one small set.
    fn small() -> &'static Dataset {
        static SET: OnceLock<Dataset> = OnceLock::new();
        SET.get_or_init(|| generate_sized("iiwa", 2023, 2).unwrap())
    }

    fn bits(d: &Demo) -> Vec<u64> {
        d.samples.iter().flatten().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn sizes_and_columns() {
        let data = small();
        assert_eq!((data.train.len(), data.test.len()), (1, 1));
        assert_eq!(data.rate_hz, RATE_HZ);
        assert_well_formed(&data.train, &COLUMNS, 105..=157);
        assert_well_formed(&data.test, &COLUMNS, 105..=157);
    }

    #[test]
    fn same_seed_same_bits_other_seed_other_data() {
        let again = generate_sized("iiwa", 2023, 1).unwrap();
        assert_eq!(bits(&again.train[0]), bits(&small().train[0]));
        let other = generate_sized("iiwa", 2024, 1).unwrap();
        assert_ne!(other.train[0], small().train[0]);
    }

    #[test]
    fn joints_reach_the_racket_pose_continuously_within_limits() {
        let arm = iiwa7();
        for d in small().train.iter().chain(&small().test) {
            for (k, row) in d.samples.iter().enumerate() {
                let q = &row[9..16];
                let racket = Isometry3::from_parts(
                    Translation3::new(row[3], row[4], row[5]),
                    UnitQuaternion::from_scaled_axis(Vector3::new(row[6], row[7], row[8])),
                );
                let e = pose_error(&arm.forward(q), &racket);
                let (dp, dr) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
                assert!(
                    dp.max(dr) < fk_tolerance(),
                    "{} sample {k}: FK off by {dp:e} m, {dr:e} rad",
                    d.name
                );
                assert!(
                    q.iter().zip(JOINT_LIMITS).all(|(a, l)| a.abs() <= l),
                    "{} sample {k}",
                    d.name
                );
            }
            for (k, w) in d.samples.windows(2).enumerate() {
                for j in 9..16 {
                    let step = (w[1][j] - w[0][j]).abs();
                    assert!(
                        step < MAX_JOINT_STEP,
                        "{} sample {k} q{}: step {step}",
                        d.name,
                        j - 8
                    );
                }
                let turn = (6..9)
                    .map(|j| (w[1][j] - w[0][j]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    turn < MAX_ROTATION_STEP,
                    "{} sample {k}: rotation vector step {turn}",
                    d.name
                );
            }
        }
    }

    #[test]
    fn the_racket_meets_the_ball() {
        for d in small().train.iter().chain(&small().test) {
            let closest = d
                .samples
                .iter()
                .map(|r| {
                    ((r[0] - r[3]).powi(2) + (r[1] - r[4]).powi(2) + (r[2] - r[5]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                closest < MEET_DISTANCE,
                "{}: closest approach {closest} m",
                d.name
            );
            // The ball starts metres away and ends moving back towards the thrower.
            let (first, last) = (&d.samples[0], &d.samples[d.len() - 1]);
            assert!(first[0] - first[3] > 1.5, "{}", d.name);
            assert!(
                last[0] > d.samples[d.len() - 2][0],
                "{}: ball not returning",
                d.name
            );
        }
    }
}
