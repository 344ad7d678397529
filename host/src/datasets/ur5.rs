//! UR5 object following (the paper's §6.1.2): a person carries an object from a start region to
//! a goal region; the UR5's flange follows it with a fixed grasp offset and a constant
//! downward-pointing tool, reaching over a box on the table.
//!
//! Geometry (metres, the arm's base frame, z up, table at z = 0). The arm's zero pose points
//! along −x, so the task lies at negative x, where the shoulder angle stays near 0 rather than
//! at the ±π cut:
//!
//! - start region: a cube of half-width 0.06 about `START` (−0.45, −0.30, 0.20), goal region the
//!   same about `GOAL` (−0.45, 0.30, 0.25);
//! - path: p(t) = p₀ + s·(p₁ − p₀) + d·sin(πs)·n with s = minimum-jerk(w(t/T)), w a monotone
//!   time warp (|a| < 0.3, |b| < 0.2, so the speed profile is skewed differently each time),
//!   d ~ U(0, 0.10) and n a random unit vector perpendicular to p₁ − p₀: a via-point bulge;
//!   the object starts and ends at rest;
//! - duration T ~ U(2, 4) s at 120 Hz (241..481 samples): peak speeds about 0.15–0.5 m/s;
//! - flange position = object + `GRASP_OFFSET` (0.10 m straight above it); tool z axis straight
//!   down (a half turn about base x), so θ5 is π/2 throughout;
//! - obstacle `OBSTACLE`: the box x ∈ [−0.36, −0.22], y ∈ [−0.25, 0.25], z ∈ [0, 0.12] on the
//!   table between the base and the path. Every link segment (between consecutive
//!   [`Arm::frames`] origins, and the tool from the flange down to the object) must keep
//!   `LINK_RADIUS` = 0.05 m from it.
//!
//! The joints come from the analytic inverse kinematics on the one branch `BRANCH`,
//! `left-up-noflip`. On these paths every elbow-down branch drives the elbow into the box; of the
//! elbow-up ones this is the branch of the UR5's zero pose (left shoulder, θ5 ≥ 0). A path on
//! which the branch fails, comes within `LINK_RADIUS` of the box, or moves a joint more than
//! `MAX_JOINT_STEP` (the UR5's 180°/s) in one sample is redrawn (about 1 in 20 are). Joint
//! angles are unwrapped sample to sample, so the trajectories are continuous.
//!
//! Observation noise N(0, 0.002²) per axis is added to the object columns only; the ee and joint
//! columns are the robot's own and noiseless (ee is the commanded flange position, which FK of
//! the joints reproduces to 1e-9 m).

use super::{
    motion::{minimum_jerk, sample_count, unwrap_near, TimeWarp},
    random::Sampler,
    Spec,
};
use crate::{
    kinematics::{ur5, ur5_inverse, Arm, Ur5Branch},
    Demo,
};
use core::f64::consts::PI;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Column names, in order.
pub(crate) const COLUMNS: [&str; 12] = [
    "obj_x", "obj_y", "obj_z", "ee_x", "ee_y", "ee_z", "q1", "q2", "q3", "q4", "q5", "q6",
];
/// Each column's unit: positions in metres, joint angles in radians.
pub(crate) const UNITS: [&str; 12] = [
    "m", "m", "m", "m", "m", "m", "rad", "rad", "rad", "rad", "rad", "rad",
];
/// Sample rate, Hz.
pub(crate) const RATE_HZ: f64 = 120.0;
/// Shortest and longest demo, seconds.
pub(crate) const DURATION: (f64, f64) = (2.0, 4.0);
/// Standard deviation of the noise on each object coordinate, metres.
pub(crate) const OBJECT_NOISE_STD: f64 = 0.002;
/// Centre of the start region, metres.
pub(crate) const START: [f64; 3] = [-0.45, -0.30, 0.20];
/// Centre of the goal region, metres.
pub(crate) const GOAL: [f64; 3] = [-0.45, 0.30, 0.25];
/// Half-width of the start and goal cubes, metres.
pub(crate) const REGION_HALF: f64 = 0.06;
/// Largest lateral (via-point) deviation from the straight path, metres.
pub(crate) const MAX_DEVIATION: f64 = 0.10;
/// Flange position minus object position, metres.
pub(crate) const GRASP_OFFSET: [f64; 3] = [0.0, 0.0, 0.10];
/// The inverse-kinematics branch every demo uses.
pub(crate) const BRANCH: Ur5Branch = Ur5Branch {
    shoulder_left: true,
    elbow_up: true,
    wrist_flip: false,
};
/// The box on the table, metres in the base frame.
pub(crate) const OBSTACLE: Aabb = Aabb {
    lo: [-0.36, -0.25, 0.0],
    hi: [-0.22, 0.25, 0.12],
};
/// Radius of the capsule around each link segment that must stay out of the box, metres.
pub(crate) const LINK_RADIUS: f64 = 0.05;
/// Largest change of any joint between consecutive samples, radians: the UR5's joint speed
/// limit of 180°/s at 120 Hz.
pub(crate) const MAX_JOINT_STEP: f64 = PI / RATE_HZ;

pub(super) const SPEC: Spec = Spec {
    name: "ur5",
    columns: &COLUMNS,
    units: &UNITS,
    demos: 60,
    train_fraction: (3, 4),
    rate_hz: RATE_HZ,
    demo,
};

/// Distinguishes this dataset's random streams from the others'.
const STREAM: u64 = 2;
/// Paths drawn per demo before giving up; with the regions above nearly every draw is accepted.
const MAX_DRAWS: usize = 1000;

/// An axis-aligned box, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Aabb {
    /// Lowest corner.
    pub lo: [f64; 3],
    /// Highest corner.
    pub hi: [f64; 3],
}

impl Aabb {
    /// Squared distance from `p` to the box (0 inside).
    fn distance_sq(&self, p: &Vector3<f64>) -> f64 {
        (0..3)
            .map(|i| {
                let out = (self.lo[i] - p[i]).max(p[i] - self.hi[i]).max(0.0);
                out * out
            })
            .sum()
    }

    /// Distance from the segment a–b to the box (0 if they meet).
    pub(crate) fn segment_distance(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        // The squared distance along the segment is convex and piecewise quadratic, with pieces
        // ending where a coordinate crosses a face plane: minimise each piece in closed form.
        let d = b - a;
        let mut cuts = [0.0; 8];
        cuts[1] = 1.0;
        let mut n = 2;
        for i in 0..3 {
            if d[i] != 0.0 {
                for plane in [self.lo[i], self.hi[i]] {
                    let t = (plane - a[i]) / d[i];
                    if t > 0.0 && t < 1.0 {
                        cuts[n] = t;
                        n += 1;
                    }
                }
            }
        }
        let cuts = &mut cuts[..n];
        cuts.sort_by(f64::total_cmp);
        let mut best = self.distance_sq(a).min(self.distance_sq(b));
        for piece in cuts.windows(2) {
            let mid = a + d * (0.5 * (piece[0] + piece[1]));
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..3 {
                let face = if mid[i] < self.lo[i] {
                    self.lo[i]
                } else if mid[i] > self.hi[i] {
                    self.hi[i]
                } else {
                    continue;
                };
                num += (a[i] - face) * d[i];
                den += d[i] * d[i];
            }
            let t = if den > 0.0 {
                (-num / den).clamp(piece[0], piece[1])
            } else {
                piece[0]
            };
            best = best.min(self.distance_sq(&(a + d * t)));
        }
        best.sqrt()
    }
}

/// Smallest distance from the UR5 at joints `q` (its link segments and the tool down to the
/// held object) to the box on the table, metres; the arm is clear when this exceeds
/// `LINK_RADIUS`.
pub(crate) fn clearance(arm: &Arm, q: &[f64]) -> f64 {
    let frames = arm.frames(q);
    let flange = frames[frames.len() - 1];
    let tool_tip = flange * nalgebra::Point3::new(0.0, 0.0, GRASP_OFFSET[2]);
    let origins: Vec<Vector3<f64>> = frames
        .iter()
        .map(|f| f.translation.vector)
        .chain([tool_tip.coords])
        .collect();
    origins
        .windows(2)
        .map(|s| OBSTACLE.segment_distance(&s[0], &s[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The tool orientation: z axis straight down (a half turn about base x).
fn tool_down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
}

/// One object path: where it starts and ends, how it bulges, and its timing.
#[derive(Clone, Debug)]
struct Path {
    start: Vector3<f64>,
    goal: Vector3<f64>,
    bulge: Vector3<f64>,
    warp: TimeWarp,
    samples: usize,
}

impl Path {
    fn draw(s: &mut Sampler) -> Self {
        let mut corner =
            |c: [f64; 3]| Vector3::from_fn(|i, _| c[i] + s.uniform(-REGION_HALF, REGION_HALF));
        let start = corner(START);
        let goal = corner(GOAL);
        // A unit vector perpendicular to the travel, at a random angle about it.
        let along = (goal - start).normalize();
        let side = along.cross(&Vector3::z()).normalize();
        let up = side.cross(&along);
        let turn = s.angle();
        let bulge = (side * turn.cos() + up * turn.sin()) * s.uniform(0.0, MAX_DEVIATION);
        let warp = TimeWarp::draw(s, 0.3, 0.2);
        let samples = sample_count(s.uniform(DURATION.0, DURATION.1), RATE_HZ);
        Self {
            start,
            goal,
            bulge,
            warp,
            samples,
        }
    }

    /// The object's true position at sample `k`.
    fn at(&self, k: usize) -> Vector3<f64> {
        let p = minimum_jerk(self.warp.at(k as f64 / (self.samples - 1) as f64));
        self.start + (self.goal - self.start) * p + self.bulge * (PI * p).sin()
    }
}

/// The joint trajectory that makes the flange follow `path` on `BRANCH`, or `None` if the branch
/// fails, the arm comes within `LINK_RADIUS` of the box, or a joint jumps.
fn follow(arm: &Arm, path: &Path) -> Option<Vec<[f64; 6]>> {
    let offset = Vector3::from(GRASP_OFFSET);
    let mut joints: Vec<[f64; 6]> = Vec::with_capacity(path.samples);
    for k in 0..path.samples {
        let target = Isometry3::from_parts(Translation3::from(path.at(k) + offset), tool_down());
        let mut q = ur5_inverse(&target, BRANCH)?;
        // The first sample keeps the solver's (−π, π]; later ones take the nearest turn.
        if let Some(prev) = joints.last() {
            for j in 0..6 {
                q[j] = unwrap_near(q[j], prev[j]);
                if (q[j] - prev[j]).abs() > MAX_JOINT_STEP {
                    return None;
                }
            }
        }
        if !(clearance(arm, &q) > LINK_RADIUS) {
            return None;
        }
        joints.push(q);
    }
    Some(joints)
}

fn demo(seed: u64, index: usize) -> Demo {
    let arm = ur5();
    let mut s = Sampler::for_demo(seed, STREAM, index);
    for _ in 0..MAX_DRAWS {
        let path = Path::draw(&mut s);
        let Some(joints) = follow(&arm, &path) else {
            continue;
        };
        let samples = joints
            .iter()
            .enumerate()
            .map(|(k, q)| {
                let obj = path.at(k);
                let ee = obj + Vector3::from(GRASP_OFFSET);
                let mut row = Vec::with_capacity(COLUMNS.len());
                row.extend(obj.iter().map(|v| v + s.normal(OBJECT_NOISE_STD)));
                row.extend(ee.iter());
                row.extend(q);
                row
            })
            .collect();
        return super::demo(SPEC.name, index, &COLUMNS, samples);
    }
    panic!("ur5: no feasible path in {MAX_DRAWS} draws; the regions or the box are mis-set");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datasets::{
        checks::{assert_deterministic, assert_well_formed},
        generate_sized,
    };

    /// FK of the joint columns against the ee columns, metres.
    const FK_TOLERANCE: f64 = 1e-9;

    #[test]
    fn box_distance_of_known_segments() {
        let b = Aabb {
            lo: [0.0, 0.0, 0.0],
            hi: [1.0, 1.0, 1.0],
        };
        let v = |x, y, z| Vector3::new(x, y, z);
        let close = |a: f64, e: f64| (a - e).abs() < 1e-12;
        // Parallel to a face, above it.
        assert!(close(
            b.segment_distance(&v(-1.0, 0.5, 1.5), &v(2.0, 0.5, 1.5)),
            0.5
        ));
        // Through the box.
        assert!(close(
            b.segment_distance(&v(-1.0, 0.5, 0.5), &v(2.0, 0.5, 0.5)),
            0.0
        ));
        // Passing an edge diagonally: nearest at the edge (1, 1, z), from the line x + y = 3.
        let d = b.segment_distance(&v(3.0, 0.0, 0.5), &v(0.0, 3.0, 0.5));
        assert!(close(d, 1.0 / 2f64.sqrt()), "{d}");
        // Nearest at an end.
        assert!(close(
            b.segment_distance(&v(2.0, 2.0, 2.0), &v(3.0, 3.0, 3.0)),
            3f64.sqrt()
        ));
        // Degenerate segment.
        assert!(close(
            b.segment_distance(&v(0.5, 0.5, 3.0), &v(0.5, 0.5, 3.0)),
            2.0
        ));
    }

    #[test]
    fn sizes_and_columns() {
        let data = generate_sized("ur5", 2023, 4).unwrap();
        assert_eq!((data.train.len(), data.test.len()), (3, 1));
        assert_eq!(data.rate_hz, RATE_HZ);
        let lengths = sample_count(DURATION.0, RATE_HZ)..=sample_count(DURATION.1, RATE_HZ);
        assert_well_formed(&data.train, &COLUMNS, lengths.clone());
        assert_well_formed(&data.test, &COLUMNS, lengths);
    }

    #[test]
    fn same_seed_same_bits_other_seed_other_data() {
        assert_deterministic("ur5", 5, 2);
    }

    #[test]
    fn arm_follows_the_object_continuously_and_clear_of_the_box() {
        let arm = ur5();
        let data = generate_sized("ur5", 2023, 8).unwrap();
        let mut durations = Vec::new();
        for d in data.train.iter().chain(&data.test) {
            durations.push(d.len());
            for (k, row) in d.samples.iter().enumerate() {
                let q = &row[6..12];
                let fk = arm.forward(q).translation.vector;
                let ee = Vector3::new(row[3], row[4], row[5]);
                assert!(
                    (fk - ee).norm() < FK_TOLERANCE,
                    "{} sample {k}: FK off by {}",
                    d.name,
                    (fk - ee).norm()
                );
                let obj = Vector3::new(row[0], row[1], row[2]);
                let grasp = ee - obj - Vector3::from(GRASP_OFFSET);
                assert!(
                    grasp.norm() < 6.0 * OBJECT_NOISE_STD,
                    "{} sample {k}",
                    d.name
                );
                assert!(
                    clearance(&arm, q) > LINK_RADIUS,
                    "{} sample {k} touches the box",
                    d.name
                );
            }
            for (k, w) in d.samples.windows(2).enumerate() {
                for j in 6..12 {
                    let step = (w[1][j] - w[0][j]).abs();
                    assert!(
                        step < MAX_JOINT_STEP,
                        "{} sample {k} joint {}: step {step}",
                        d.name,
                        j - 5
                    );
                }
            }
        }
        assert!(
            durations.iter().max() > durations.iter().min(),
            "durations vary"
        );
    }

    #[test]
    fn the_box_rules_out_every_elbow_down_branch() {
        // On the elbow-down branches the same flange targets drive the arm into the box: the
        // joint-space trajectory is what keeps the demonstrations collision-free.
        let arm = ur5();
        let data = generate_sized("ur5", 2023, 4).unwrap();
        for branch in Ur5Branch::ALL.into_iter().filter(|b| !b.elbow_up) {
            for d in &data.train {
                let hits = d
                    .samples
                    .iter()
                    .filter(|row| {
                        let target = Isometry3::from_parts(
                            Translation3::new(row[3], row[4], row[5]),
                            tool_down(),
                        );
                        ur5_inverse(&target, branch)
                            .is_none_or(|q| clearance(&arm, &q) <= LINK_RADIUS)
                    })
                    .count();
                assert!(
                    hits * 2 > d.len(),
                    "{} on {branch}: clear on {} of {} samples",
                    d.name,
                    d.len() - hits,
                    d.len()
                );
            }
        }
    }

    #[test]
    fn the_branch_is_the_named_one() {
        assert_eq!(Ur5Branch::from_name("left-up-noflip"), Some(BRANCH));
    }
}
