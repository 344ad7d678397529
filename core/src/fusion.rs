//! Precision-weighted fusion of the two joint-space estimates (eq. 7; eq. 34 as printed has
//! its terms swapped: each mean is weighted by the *other's* variance).

use crate::{
    layout::MAX_DOFS,
    linalg::{cholesky_in_place, Square},
    Estimate, Real,
};

/// Fuses one dof: (μ, σ²) with (μ*, σ*²). An infinite variance yields the other estimate; two
/// zero variances yield the midpoint with zero variance.
#[inline]
pub fn fuse_dof<T: Real>(mean: T, var: T, mean_star: T, var_star: T) -> (T, T) {
    if !var.is_finite() {
        return (mean_star, var_star);
    }
    if !var_star.is_finite() {
        return (mean, var);
    }
    let total = var + var_star;
    if !(total > T::ZERO) {
        return ((mean + mean_star) * T::HALF, T::ZERO);
    }
    (
        (mean_star * var + mean * var_star) / total,
        var * var_star / total,
    )
}

/// Per-joint fusion of ξ^J (`joint`) and ξ^J* (`mapped`); the shorter length wins.
pub fn fuse<T: Real>(joint: &Estimate<T>, mapped: &Estimate<T>) -> Estimate<T> {
    let mut out = Estimate::empty(joint.len().min(mapped.len()));
    for i in 0..out.len {
        let (m, v) = fuse_dof(joint.mean[i], joint.var[i], mapped.mean[i], mapped.var[i]);
        out.mean[i] = m;
        out.var[i] = v;
    }
    out
}

/// The product of two Gaussians N(μ, Σ)·N(μ*, Σ* + D) over all joints: Σ̂ = Σ S⁻¹ (Σ* + D),
/// μ̂ = μ + Σ S⁻¹ (μ* − μ) with S = Σ + Σ* + D, where D, 16 ε_T times the diagonal of Σ + Σ*,
/// stands for the rounding of covariances estimated in `T`. `None` when S is not positive
/// definite or the result is not finite (the caller falls back to [`fuse`]).
///
/// Evaluated in f64 whatever `T` (a few hundred operations on at most 16×16 values), as the
/// update of N(μ, Σ) by an observation μ* of noise Σ* + D: the gain K = Σ S⁻¹ from the
/// Cholesky factor of S, μ̂ = μ + K (μ* − μ), and each variance as Σ_ii less a sum of squares
/// from the same factor (or (Σ* + D)_ii less its own, whichever diagonal is smaller), clamped
/// at 0. When the joint estimate is confident and the mapped one nearly singular, S is
/// conditioned to 1e8 and more: the product form in f32 had commanded −1063 rad where the exact
/// answer is 0.88, and the gain form in f32 was still off by radians (test
/// `an_ill_conditioned_sum_fuses_near_the_exact_answer_in_f32`). f64 is IEEE arithmetic on the
/// host and in the board's software floats alike, so both give the same bits.
pub fn fuse_full<T: Real>(
    joint: &Estimate<T>,
    cov: &Square<T>,
    mapped: &Estimate<T>,
    cov_star: &Square<T>,
) -> Option<Estimate<T>> {
    type F = f64;
    let n = joint.len().min(mapped.len()).min(MAX_DOFS);
    // The inputs are read in f64 where they are used (exactly, as a copy would hold them): on
    // the board each n×n copy had been 2 KiB of stack and a pass of software conversions.
    let c = |i: usize, j: usize| cov[i][j].to_f64();
    let cs = |i: usize, j: usize| cov_star[i][j].to_f64();
    // Σ and Σ* are sums over the members in the filter's scalar, entry (i, j) off by about
    // eps·√(S_ii S_jj). Where both are near zero in some direction (the LMO maps a 3-dof task
    // space onto 6 joints: Σ* has rank about 3) that rounding made Σ + Σ* indefinite in most
    // steps of a `ur5` replay, and the fusion fell back to per-joint. A floor of 16 eps times
    // each joint's own diagonal keeps the sum positive definite: the same relative floor on
    // every joint whatever its scale, so a fusion that is well conditioned joint by joint moves
    // by about 16 eps relative.
    let eps = T::EPSILON.to_f64();
    let mut floor = [F::ZERO; MAX_DOFS];
    let mut sum: Square<F> = [[F::ZERO; MAX_DOFS]; MAX_DOFS];
    for i in 0..n {
        for j in 0..n {
            sum[i][j] = c(i, j) + cs(i, j);
        }
        floor[i] = F::from_usize(16) * eps * sum[i][i];
        sum[i][i] += floor[i];
    }
    if !cholesky_in_place(&mut sum, n) {
        return None;
    }
    // K = Σ S⁻¹ with S = Σ + Σ* + D = L Lᵀ (D the floor), row by row: row i is S⁻¹ times Σ's
    // column i (S and Σ are symmetric). On the way, w = L⁻¹ Σ's column i gives the fused
    // variance Σ̂_ii = Σ_ii − ‖w‖² (Σ̂ = Σ − Σ S⁻¹ Σ = Σ S⁻¹ (Σ* + D)), or from the other side,
    // (Σ* + D)_ii less the same norm of its own column, whichever diagonal is smaller. The
    // subtraction cancels digits where the two estimates are strongly correlated (3 of f64's
    // 16 for a correlation of 0.999); the clamp at 0 catches the rest.
    /// Column i of the n×n matrix `a`, `extra` added on the diagonal.
    fn column(a: impl Fn(usize, usize) -> F, n: usize, i: usize, extra: F) -> [F; MAX_DOFS] {
        let mut col = [F::ZERO; MAX_DOFS];
        for (k, ck) in col.iter_mut().enumerate().take(n) {
            *ck = a(k, i) + if k == i { extra } else { F::ZERO };
        }
        col
    }
    let norm = |w: &[F; MAX_DOFS]| w.iter().take(n).fold(F::ZERO, |acc, &v| acc + v * v);
    let mut out = Estimate::empty(n);
    for i in 0..n {
        let mut row = column(c, n, i, F::ZERO);
        crate::linalg::forward_substitute(&sum, &mut row, n);
        let var = if c(i, i) <= cs(i, i) + floor[i] {
            c(i, i) - norm(&row)
        } else {
            let mut other = column(cs, n, i, floor[i]);
            crate::linalg::forward_substitute(&sum, &mut other, n);
            cs(i, i) + floor[i] - norm(&other)
        };
        crate::linalg::backward_substitute(&sum, &mut row, n);
        let step = row
            .iter()
            .zip(mapped.mean.iter().zip(&joint.mean))
            .take(n)
            .fold(F::ZERO, |acc, (&kij, (&ms, &m))| {
                acc + kij * (ms.to_f64() - m.to_f64())
            });
        let (mean, var) = (joint.mean[i].to_f64() + step, var.max_of(F::ZERO));
        if !(mean.is_finite() && var.is_finite()) {
            return None;
        }
        out.mean[i] = T::from_f64(mean);
        out.var[i] = T::from_f64(var);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_closed_form() {
        let (m, v) = fuse_dof(1.0, 4.0, 3.0, 1.0);
        // weights: 3 gets 4/(5), 1 gets 1/5
        assert!((m - (3.0 * 4.0 + 1.0 * 1.0) / 5.0).abs() < 1e-15);
        assert!((v - 4.0 / 5.0).abs() < 1e-15);
    }

    #[test]
    fn infinitely_uncertain_side_returns_the_other() {
        assert_eq!(fuse_dof(1.0, f64::INFINITY, 3.0, 0.5), (3.0, 0.5));
        assert_eq!(fuse_dof(1.0, 0.2, 3.0, f64::INFINITY), (1.0, 0.2));
        // A huge but finite variance tends to the same answer.
        let (m, v) = fuse_dof(1.0, 1e12, 3.0, 0.5);
        assert!((m - 3.0).abs() < 1e-9 && (v - 0.5).abs() < 1e-9);
    }

    #[test]
    fn the_rounding_floor_is_each_joints_own() {
        // Two joints on different scales, both estimates alike: each joint's fusion halves its
        // variance and meets half way. A floor from the mean diagonal (2e-6 here) had drowned
        // the small joint's variances and left its mean at 5e-4.
        let mut cov = [[0.0f32; MAX_DOFS]; MAX_DOFS];
        (cov[0][0], cov[1][1]) = (1e-9, 1.0);
        let joint = Estimate::from_parts(&[0.0f32, 0.0], &[1e-9, 1.0]);
        let mapped = Estimate::from_parts(&[1.0f32, 1.0], &[1e-9, 1.0]);
        let fused = fuse_full(&joint, &cov, &mapped, &cov).expect("fused");
        for (i, var) in [(0, 5e-10), (1, 0.5)] {
            let (m, v) = (f64::from(fused.mean()[i]), f64::from(fused.var()[i]));
            assert!((m - 0.5).abs() < 1e-5, "dof {i}: mean {m}");
            assert!((v - var).abs() < 1e-5 * var, "dof {i}: variance {v}");
        }
    }

    #[test]
    fn covariances_made_indefinite_by_rounding_still_fuse() {
        // Σ* of rank 1 as f32 sums leave it, the off-diagonal one ulp above the diagonal
        // (eigenvalues 0.5 and −3e-8), beside a Σ smaller than that rounding: the sum is
        // indefinite, and the fusion had fallen back to per-joint.
        let mut cov = [[0.0f32; MAX_DOFS]; MAX_DOFS];
        let mut cov_star = [[0.0f32; MAX_DOFS]; MAX_DOFS];
        let above = f32::from_bits(0.25f32.to_bits() + 1);
        (cov[0][0], cov[1][1]) = (1e-8, 1e-8);
        (cov_star[0][0], cov_star[1][1]) = (0.25, 0.25);
        (cov_star[0][1], cov_star[1][0]) = (above, above);
        let joint = Estimate::from_parts(&[0.1f32, 0.2], &[1e-8, 1e-8]);
        let mapped = Estimate::from_parts(&[0.3f32, 0.1], &[0.25, 0.25]);
        let fused = fuse_full(&joint, &cov, &mapped, &cov_star).expect("fused");
        for i in 0..2 {
            let (m, v) = (fused.mean()[i], fused.var()[i]);
            let (lo, hi) = (
                joint.mean()[i].min(mapped.mean()[i]),
                joint.mean()[i].max(mapped.mean()[i]),
            );
            assert!((lo..=hi).contains(&m), "dof {i}: mean {m}");
            assert!((0.0..=joint.var()[i]).contains(&v), "dof {i}: variance {v}");
        }
    }

    #[test]
    fn full_fusion_with_diagonal_covariances_equals_per_dof_fusion() {
        let joint = Estimate::from_parts(&[1.0, 2.0], &[4.0, 0.5]);
        let mapped = Estimate::from_parts(&[3.0, -1.0], &[1.0, 2.0]);
        let mut c = [[0.0; MAX_DOFS]; MAX_DOFS];
        let mut cs = [[0.0; MAX_DOFS]; MAX_DOFS];
        c[0][0] = 4.0;
        c[1][1] = 0.5;
        cs[0][0] = 1.0;
        cs[1][1] = 2.0;
        let full = fuse_full(&joint, &c, &mapped, &cs).unwrap();
        let diag = fuse(&joint, &mapped);
        for i in 0..2 {
            assert!((full.mean()[i] - diag.mean()[i]).abs() < 1e-12);
            assert!((full.var()[i] - diag.var()[i]).abs() < 1e-12);
        }
    }

    /// The two estimates of a `ur5` replay with `fusion = "full"` (f32, test demo 050, sample
    /// 13): a confident joint estimate and a nearly singular mapped one. Their product, done in
    /// f64 by nalgebra as the formula reads, is near both means; fusing the f32 values must be
    /// too, with variances between 0 and the joint estimate's.
    #[test]
    fn an_ill_conditioned_sum_fuses_near_the_exact_answer_in_f32() {
        let mu: [f64; 6] = [
            0.3175349831581116,
            -0.894719123840332,
            0.882725715637207,
            1.5859320163726807,
            1.5739387273788452,
            -1.2564036846160889,
        ];
        let mu_star: [f64; 6] = [
            0.30935198068618774,
            -0.9353393912315369,
            0.9026768803596497,
            1.482106328010559,
            1.4494445323944092,
            -1.140092372894287,
        ];
        let c: [[f64; 6]; 6] = [
            [
                0.0001592676853761077,
                2.095643139909953e-05,
                1.2804263178622932e-06,
                -1.5859903214732185e-05,
                6.376936653396115e-06,
                0.00015289180737454444,
            ],
            [
                2.095643139909953e-05,
                0.0002780177746899426,
                -0.0003928778460249305,
                0.00011346113024046645,
                -1.3988257023811457e-06,
                2.2354743123287335e-05,
            ],
            [
                1.2804263178622932e-06,
                -0.0003928778460249305,
                0.0007714528474025428,
                -0.00037711122422479093,
                1.4644148222942022e-06,
                -1.8282497649124707e-07,
            ],
            [
                -1.5859903214732185e-05,
                0.00011346113024046645,
                -0.00037711122422479093,
                0.000266960880253464,
                3.309987732791342e-06,
                -1.9170696759829298e-05,
            ],
            [
                6.376936653396115e-06,
                -1.3988257023811457e-06,
                1.4644148222942022e-06,
                3.309987732791342e-06,
                3.3755829917936353e-06,
                3.001189725182485e-06,
            ],
            [
                0.00015289180737454444,
                2.2354743123287335e-05,
                -1.8282497649124707e-07,
                -1.9170696759829298e-05,
                3.001189725182485e-06,
                0.00014989182818681002,
            ],
        ];
        let c_star: [[f64; 6]; 6] = [
            [
                0.011712318286299706,
                0.018802005797624588,
                -0.028714291751384735,
                -0.010472285561263561,
                -0.020384633913636208,
                0.032096970826387405,
            ],
            [
                0.018802005797624588,
                0.26459604501724243,
                -0.38073956966400146,
                0.04333397373557091,
                -0.072809599339962,
                0.09161157160997391,
            ],
            [
                -0.028714291751384735,
                -0.38073956966400146,
                0.5503394603729248,
                -0.05831791087985039,
                0.11128207296133041,
                -0.13999634981155396,
            ],
            [
                -0.010472285561263561,
                0.04333397373557091,
                -0.05831791087985039,
                0.04141472652554512,
                0.026430778205394745,
                -0.03690309450030327,
            ],
            [
                -0.020384633913636208,
                -0.072809599339962,
                0.11128207296133041,
                0.026430778205394745,
                0.06490329653024673,
                -0.08528797328472137,
            ],
            [
                0.032096970826387405,
                0.09161157160997391,
                -0.13999634981155396,
                -0.03690309450030327,
                -0.08528797328472137,
                0.11738501489162445,
            ],
        ];
        let n = 6;
        let (sigma, sigma_star) = (
            nalgebra::Matrix6::<f64>::from_fn(|i, j| c[i][j]),
            nalgebra::Matrix6::<f64>::from_fn(|i, j| c_star[i][j]),
        );
        let sum_inv = (sigma + sigma_star).try_inverse().expect("invertible");
        let (m, ms) = (
            nalgebra::Vector6::from_column_slice(&mu),
            nalgebra::Vector6::from_column_slice(&mu_star),
        );
        let exact_mean = sigma_star * sum_inv * m + sigma * sum_inv * ms;
        let exact_cov = sigma * sum_inv * sigma_star;

        let mut cov = [[0.0f32; MAX_DOFS]; MAX_DOFS];
        let mut cov_star = [[0.0f32; MAX_DOFS]; MAX_DOFS];
        for i in 0..n {
            for j in 0..n {
                cov[i][j] = c[i][j] as f32;
                cov_star[i][j] = c_star[i][j] as f32;
            }
        }
        let f32s = |v: &[f64]| -> [f32; 6] { core::array::from_fn(|i| v[i] as f32) };
        let joint = Estimate::from_parts(
            &f32s(&mu),
            &core::array::from_fn::<f32, 6, _>(|i| cov[i][i]),
        );
        let mapped = Estimate::from_parts(
            &f32s(&mu_star),
            &core::array::from_fn::<f32, 6, _>(|i| cov_star[i][i]),
        );
        let fused = fuse_full(&joint, &cov, &mapped, &cov_star).expect("positive definite");
        for i in 0..n {
            let (mean, var) = (f64::from(fused.mean()[i]), f64::from(fused.var()[i]));
            assert!(
                (mean - exact_mean[i]).abs() < 1e-5,
                "dof {i}: {mean} against {}",
                exact_mean[i]
            );
            assert!(
                (var - exact_cov[(i, i)]).abs() <= 1e-4 * exact_cov[(i, i)],
                "dof {i}: variance {var} against {}",
                exact_cov[(i, i)]
            );
            assert!(var >= 0.0 && var <= c[i][i], "dof {i}: variance {var}");
        }
    }
}
