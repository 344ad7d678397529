//! The kinematic mapping of a task-space estimate into joint space through the robot's own
//! Jacobian (eq. 3–4): the reference the LMO replaces (paper Fig. 7).

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

/// Singular values below this fraction of the largest are treated as zero in the
/// pseudo-inverse. Near a singularity J⁺ then drops the lost direction instead of amplifying
/// it by 1/σ; 1e-9 keeps every direction of a well-conditioned arm (σ ratios of 1e-3 at most
/// in its workspace) exact.
pub const PINV_RTOL: f64 = 1e-9;

/// The Moore–Penrose pseudo-inverse J⁺ by SVD, singular values below [`PINV_RTOL`]·σ_max
/// dropped. `None` when the SVD does not converge (a non-finite Jacobian).
pub fn pseudo_inverse(j: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let svd = j.clone().try_svd(true, true, f64::EPSILON, 10_000)?;
    let tol = PINV_RTOL * svd.singular_values.max();
    svd.pseudo_inverse(tol).ok()
}

/// Maps task-space estimates into joint space by eq. 3–4, from q_0 (taken as exact: the
/// paper starts from the observed joint angles, so Σ_0 = 0):
///
/// q_{t+1} = q_t + J⁺(q_t) (ξ^T_{t+1} − ξ^T_t),  Σ_{t+1} = Σ_t + J⁺(q_t) Σ^T_t J⁺(q_t)ᵀ,
///
/// with Σ^T_t = diag(`task_vars[t]`), the task covariance at the step's start as eq. 4 prints
/// it (so Σ grows by one task covariance per sample). `jacobian(q)` returns the robot's
/// Jacobian (6×dof, or 3×dof with position rows only); its first `rows` rows are used, to
/// match task estimates of `rows` values (3 for a position-only task space). Returns per
/// sample the joint mean and the diagonal of Σ, starting with (q_0, 0); once the SVD fails
/// (non-finite Jacobian) the rest is NaN.
///
/// The task step is the difference of the estimates, value by value: right for positions (and a
/// planar angle); a whole pose with a rotation vector takes [`kinematic_map_pose`].
///
/// # Panics
/// When `task_means` and `task_vars` differ in length, a task sample does not hold `rows`
/// values, or the Jacobian has fewer than `rows` rows or not q_0's number of columns.
pub fn kinematic_map(
    q0: &[f64],
    task_means: &[Vec<f64>],
    task_vars: &[Vec<f64>],
    jacobian: impl Fn(&[f64]) -> DMatrix<f64>,
    rows: usize,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let difference = |from: &[f64], to: &[f64]| {
        DVector::from_iterator(rows, to.iter().zip(from).map(|(b, a)| b - a))
    };
    map(q0, task_means, task_vars, jacobian, rows, difference)
}

/// [`kinematic_map`] for a whole-pose task space, each sample the flange position then its
/// rotation vector (6 values, the Jacobian's 6 rows): the angular step is the rotation vector
/// of R(r_{t+1})·R(r_t)⁻¹, the base-frame rotation between the two orientations that the
/// Jacobian's angular rows take, not r_{t+1} − r_t, which is that only for small rotations
/// or a fixed axis. The variances are still taken as eq. 4 prints them, per task value.
///
/// # Panics
/// As [`kinematic_map`] with `rows` = 6.
pub fn kinematic_map_pose(
    q0: &[f64],
    task_means: &[Vec<f64>],
    task_vars: &[Vec<f64>],
    jacobian: impl Fn(&[f64]) -> DMatrix<f64>,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let rotation = |r: &[f64]| UnitQuaternion::from_scaled_axis(Vector3::new(r[3], r[4], r[5]));
    let difference = |from: &[f64], to: &[f64]| {
        let angular = (rotation(to) * rotation(from).inverse()).scaled_axis();
        DVector::from_column_slice(&[
            to[0] - from[0],
            to[1] - from[1],
            to[2] - from[2],
            angular.x,
            angular.y,
            angular.z,
        ])
    };
    map(q0, task_means, task_vars, jacobian, 6, difference)
}

/// Eq. 3–4 with the task step ξ_{t+1} − ξ_t given by `difference(ξ_t, ξ_{t+1})`.
fn map(
    q0: &[f64],
    task_means: &[Vec<f64>],
    task_vars: &[Vec<f64>],
    jacobian: impl Fn(&[f64]) -> DMatrix<f64>,
    rows: usize,
    difference: impl Fn(&[f64], &[f64]) -> DVector<f64>,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    assert_eq!(
        task_means.len(),
        task_vars.len(),
        "task means and variances"
    );
    let dofs = q0.len();
    let check = |v: &[f64]| assert_eq!(v.len(), rows, "task sample length");
    let mut q = DVector::from_column_slice(q0);
    let mut sigma = DMatrix::zeros(dofs, dofs);
    let mut out = Vec::with_capacity(task_means.len());
    if task_means.is_empty() {
        return out;
    }
    out.push((q0.to_vec(), vec![0.0; dofs]));
    for t in 1..task_means.len() {
        let full = jacobian(q.as_slice());
        assert!(
            full.nrows() >= rows && full.ncols() == dofs,
            "Jacobian is {}×{}, need at least {rows}×{dofs}",
            full.nrows(),
            full.ncols()
        );
        match pseudo_inverse(&full.rows(0, rows).into_owned()) {
            Some(pinv) => {
                // eq. 3
                let (from, to, var) = (&task_means[t - 1], &task_means[t], &task_vars[t - 1]);
                [from, to, var].into_iter().for_each(|v| check(v));
                q += &pinv * difference(from, to);
                // eq. 4
                let var = DMatrix::from_diagonal(&DVector::from_column_slice(var));
                sigma += &pinv * var * pinv.transpose();
            }
            None => {
                q.fill(f64::NAN);
                sigma.fill(f64::NAN);
            }
        }
        out.push((q.as_slice().to_vec(), sigma.diagonal().as_slice().to_vec()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINKS: [f64; 3] = [1.0, 0.8, 0.5];

    /// End-effector position of a planar arm with the first `q.len()` links.
    fn forward(q: &[f64]) -> [f64; 2] {
        let (mut x, mut y, mut angle) = (0.0, 0.0, 0.0);
        for (qi, l) in q.iter().zip(LINKS) {
            angle += qi;
            x += l * angle.cos();
            y += l * angle.sin();
        }
        [x, y]
    }

    /// Rows x, y and the planar orientation (Σq).
    fn jacobian(q: &[f64]) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(3, q.len());
        let mut angles = Vec::new();
        let mut angle = 0.0;
        for qi in q {
            angle += qi;
            angles.push(angle);
        }
        for c in 0..q.len() {
            for (k, &a) in angles.iter().enumerate().skip(c) {
                j[(0, c)] -= LINKS[k] * a.sin();
                j[(1, c)] += LINKS[k] * a.cos();
            }
            j[(2, c)] = 1.0;
        }
        j
    }

    /// Elbow-down inverse kinematics of the two-link arm.
    fn inverse(p: [f64; 2]) -> [f64; 2] {
        let [l1, l2, _] = LINKS;
        let c2 = (p[0] * p[0] + p[1] * p[1] - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let q2 = c2.acos();
        let q1 = p[1].atan2(p[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        [q1, q2]
    }

    /// A quarter circle of radius 0.2 m around (1.0, 0.6) m in `samples` steps.
    fn path(samples: usize) -> Vec<Vec<f64>> {
        (0..samples)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 * k as f64 / (samples - 1) as f64;
                vec![1.0 + 0.2 * a.cos(), 0.6 + 0.2 * a.sin()]
            })
            .collect()
    }

    /// 200 steps of about 1.6 mm along a 0.31 m arc: eq. 3 is an explicit first-order step, so
    /// q drifts from the IK solution by O(Σ|Δξ|²), measured at 3.0e-4 rad (and 2.3e-4 m for the
    /// redundant arm's end effector).
    const IK_TOLERANCE: f64 = 5e-4;

    /// A joint mean and its variance per dof.
    type Joint = (Vec<f64>, Vec<f64>);

    /// Largest joint error against the elbow-down IK along `samples` samples of the path.
    fn worst_joint_error(samples: usize) -> (f64, Vec<Joint>) {
        let path = path(samples);
        let vars = vec![vec![1e-6, 4e-6]; path.len()];
        let q0 = inverse([path[0][0], path[0][1]]);
        let out = kinematic_map(&q0, &path, &vars, jacobian, 2);
        assert_eq!(out.len(), path.len());
        let mut worst: f64 = 0.0;
        for (p, (q, _)) in path.iter().zip(&out) {
            let ik = inverse([p[0], p[1]]);
            worst = worst.max((q[0] - ik[0]).abs()).max((q[1] - ik[1]).abs());
        }
        (worst, out)
    }

    #[test]
    fn two_link_arm_follows_the_ik_solution() {
        let (worst, out) = worst_joint_error(200);
        assert!(worst < IK_TOLERANCE, "largest joint error {worst}");
        // First order: half the step, half the drift.
        let (finer, _) = worst_joint_error(400);
        assert!(finer < 0.6 * worst, "{finer} vs {worst}");
        // Σ grows every step and stays positive.
        let vars_out: Vec<f64> = out.iter().map(|(_, v)| v[0]).collect();
        assert_eq!(vars_out[0], 0.0);
        assert!(vars_out.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn redundant_arm_tracks_the_path_with_position_rows_only() {
        let path = path(200);
        let vars = vec![vec![0.0, 0.0]; path.len()];
        let q0 = [0.3, 0.9, -0.6];
        // Start on the path: move the first point to where q0 puts the end effector.
        let p0 = forward(&q0);
        let shift = [p0[0] - path[0][0], p0[1] - path[0][1]];
        let shifted: Vec<Vec<f64>> = path
            .iter()
            .map(|p| vec![p[0] + shift[0], p[1] + shift[1]])
            .collect();
        let out = kinematic_map(&q0, &shifted, &vars, jacobian, 2);
        for (p, (q, v)) in shifted.iter().zip(&out) {
            let f = forward(q);
            let e = ((f[0] - p[0]).powi(2) + (f[1] - p[1]).powi(2)).sqrt();
            assert!(e < IK_TOLERANCE, "{e}");
            assert!(v.iter().all(|&x| x == 0.0));
        }
    }

    #[test]
    fn constant_jacobian_adds_the_mapped_task_covariance_each_step() {
        let j = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.0, 0.5]);
        let pinv = j.clone().try_inverse().unwrap();
        let means = vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![3.0, 0.0]];
        let vars = vec![vec![0.1, 0.2]; 3];
        let out = kinematic_map(&[0.5, -0.5], &means, &vars, |_| j.clone(), 2);
        let step =
            &pinv * DMatrix::from_diagonal(&DVector::from_vec(vec![0.1, 0.2])) * pinv.transpose();
        let q2 = DVector::from_vec(vec![0.5, -0.5]) + &pinv * DVector::from_vec(vec![3.0, 0.0]);
        for d in 0..2 {
            assert!((out[2].0[d] - q2[d]).abs() < 1e-12);
            assert!((out[2].1[d] - 2.0 * step[(d, d)]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_pose_task_steps_by_the_rotation_between_orientations() {
        // Three joints that turn the flange about the base x, y and z axes (J = [0; I]) follow
        // a rotation about x by 0.5 rad from R_z(2): their angles must end at (0.5, 0, 0).
        let j = DMatrix::from_fn(6, 3, |r, c| if r == c + 3 { 1.0 } else { 0.0 });
        let start = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 2.0));
        let means: Vec<Vec<f64>> = (0..=50)
            .map(|k| {
                let about_x = Vector3::new(0.5 * f64::from(k) / 50.0, 0.0, 0.0);
                let r = (UnitQuaternion::from_scaled_axis(about_x) * start).scaled_axis();
                vec![0.0, 0.0, 0.0, r.x, r.y, r.z]
            })
            .collect();
        let vars = vec![vec![0.0; 6]; means.len()];
        let pose = kinematic_map_pose(&[0.0; 3], &means, &vars, |_| j.clone());
        let q = &pose.last().unwrap().0;
        for (got, want) in q.iter().zip([0.5, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-12, "{q:?}");
        }
        // Differences of rotation vectors, as the baseline had taken them: far off.
        let linear = kinematic_map(&[0.0; 3], &means, &vars, |_| j.clone(), 6);
        let q = &linear.last().unwrap().0;
        assert!((q[0] - 0.5).abs() + q[1].abs() > 0.1, "{q:?}");
    }

    #[test]
    fn singular_directions_are_dropped() {
        // Stretched straight out: the radial direction is lost.
        let j = jacobian(&[0.0, 0.0]).rows(0, 2).into_owned();
        let pinv = pseudo_inverse(&j).unwrap();
        assert!(pinv.iter().all(|v| v.is_finite() && v.abs() < 10.0));
        let zero = DMatrix::zeros(2, 2);
        assert_eq!(pseudo_inverse(&zero), Some(DMatrix::zeros(2, 2)));
        let q = kinematic_map(
            &[0.1],
            &[vec![0.0], vec![1.0]],
            &[vec![0.0], vec![0.0]],
            |_| DMatrix::zeros(1, 1),
            1,
        );
        assert_eq!(q[1].0, vec![0.1]);
    }
}
