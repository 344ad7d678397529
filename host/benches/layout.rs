//! Would members side by side in vector lanes pay? `cargo bench -p tandem-host --bench layout`.
//!
//! The filter keeps the ensemble member after member, and its per-member passes (the
//! predictions h(x), the estimate) run one member at a time: a space's D dofs are one short
//! vector, and each member pays its own loop overhead. This times the estimate pass's
//! arithmetic (each member's task and joint values φ·w_d, its LMO map L ξ^T, and the running
//! moments of the three) at the `ur5` and `iiwa` sizes on synthetic values, in two layouts:
//!
//! - **member after member**, as the ensemble is stored now; a lean loop (its dof counts fixed,
//!   everything else known only at run time), about half the instructions of the filter's own
//!   estimate per member, so it flatters this layout;
//! - **lane groups**: eight members' copies of each state entry side by side, so each
//!   multiply-add runs for eight members at once.
//!
//! The basis values are given (both layouts evaluate them eight members at a time already).
//! The lane layout sums the moments per lane and then across the lanes, which is another order
//! than member after member: it would change the filter's bits (and the board's, which would
//! have to take the same order). This measures speed only; the printed check values show that
//! both compute the same sums up to rounding.
//!
//! The two layouts are timed in turn, pass for pass, and the median of the pairs' ratios is
//! printed: the machine's speed drifts by up to 2× within minutes, which moves the two medians
//! apart when each is taken in a run of its own (2.0× to 4.0× at `ur5` over three such runs).
//!
//! Measured in session 11, three runs: paired ratio 2.71×, 2.86×, 2.97× at `ur5` (E = 40, whole
//! groups) and 3.15×, 3.21×, 3.27× at `iiwa` (E = 136). The layout change itself (every pass of
//! `filter.rs`, the cross-covariance's order on the host and the board, the public member
//! accessors, the ensemble's order in `Filter::with_rng`) is not made.

use std::{hint::black_box, time::Instant};

/// Members side by side in a lane group (one AVX2 vector of f32).
const L: usize = 8;
/// Basis functions of the task and joint spaces at both sizes (DESIGN.md §8).
const BASIS: usize = 9;
/// Where the LMO's first term starts in a member (after δ and δ̇).
const LMO: usize = 2;
/// Timed passes per layout and size.
const RUNS: usize = 20_000;

/// A size: N, the task and joint spaces' first weights, E.
struct Size {
    name: &'static str,
    n: usize,
    task: usize,
    joint: usize,
    e: usize,
}

/// Lane group `g`'s basis values: `[f][l]`, function f at member l's phase.
type Phi = [[f32; L]; BASIS];

/// A space's values of one member: φ·w_d for each dof d, each sum over the functions in order.
#[inline(always)]
fn member_dots<const D: usize>(x: &[f32], start: usize, phi: &Phi, l: usize) -> [f32; D] {
    let weights = x.get(start..start + BASIS * D).unwrap_or(&[]);
    let mut sums = [0.0f32; D];
    for (p, w) in phi.iter().zip(weights.chunks_exact(D)) {
        for (s, &v) in sums.iter_mut().zip(w) {
            *s += p[l] * v;
        }
    }
    sums
}

/// Running sums of u and u² with u = v − the first member's v.
struct Moments<const D: usize> {
    shift: Option<[f32; D]>,
    sum: [f32; D],
    sum_sq: [f32; D],
}

impl<const D: usize> Moments<D> {
    fn new() -> Self {
        Self {
            shift: None,
            sum: [0.0; D],
            sum_sq: [0.0; D],
        }
    }

    #[inline(always)]
    fn add(&mut self, v: &[f32; D]) {
        let shift = *self.shift.get_or_insert(*v);
        for d in 0..D {
            let u = v[d] - shift[d];
            self.sum[d] += u;
            self.sum_sq[d] += u * u;
        }
    }

    fn check(&self) -> f32 {
        self.sum.iter().chain(&self.sum_sq).sum()
    }
}

/// The pass member after member: `ensemble` holds E members of N values.
#[inline(never)]
fn by_member<const DT: usize, const DJ: usize>(size: &Size, ensemble: &[f32], phi: &[Phi]) -> f32 {
    let (n, task, joint) = black_box((size.n, size.task, size.joint));
    let (mut t, mut j, mut m) = (Moments::<DT>::new(), Moments::<DJ>::new(), Moments::new());
    for (chunk, phi) in ensemble.chunks(n * L).zip(phi) {
        for (l, x) in chunk.chunks_exact(n).enumerate() {
            let xt = member_dots::<DT>(x, task, phi, l);
            let xj = member_dots::<DJ>(x, joint, phi, l);
            let mut xm = [0.0f32; DJ];
            let term = x.get(LMO..LMO + DT * DJ).unwrap_or(&[]);
            for (column, &v) in term.chunks_exact(DJ).zip(&xt) {
                for (o, &lij) in xm.iter_mut().zip(column) {
                    *o += lij * v;
                }
            }
            t.add(&xt);
            j.add(&xj);
            m.add(&xm);
        }
    }
    t.check() + j.check() + m.check()
}

/// a + p·w, lane by lane.
#[inline(always)]
fn madd(a: [f32; L], p: [f32; L], w: [f32; L]) -> [f32; L] {
    std::array::from_fn(|l| a[l] + p[l] * w[l])
}

/// A space's values of a lane group's eight members: `[d][l]`.
#[inline(always)]
fn lane_dots<const D: usize>(group: &[[f32; L]], start: usize, phi: &Phi) -> [[f32; L]; D] {
    let weights = group.get(start..start + BASIS * D).unwrap_or(&[]);
    let mut sums = [[0.0f32; L]; D];
    for (&p, w) in phi.iter().zip(weights.chunks_exact(D)) {
        for (s, &wd) in sums.iter_mut().zip(w) {
            *s = madd(*s, p, wd);
        }
    }
    sums
}

/// Running sums per lane, shifted by the first member's values.
struct LaneMoments<const D: usize> {
    shift: Option<[[f32; L]; D]>,
    sum: [[f32; L]; D],
    sum_sq: [[f32; L]; D],
}

impl<const D: usize> LaneMoments<D> {
    fn new() -> Self {
        Self {
            shift: None,
            sum: [[0.0; L]; D],
            sum_sq: [[0.0; L]; D],
        }
    }

    #[inline(always)]
    fn add(&mut self, v: &[[f32; L]; D]) {
        // Every lane shifted by member 0's value of the dof.
        let shift = *self.shift.get_or_insert_with(|| v.map(|d| [d[0]; L]));
        let sums = self.sum.as_flattened_mut().iter_mut();
        let squares = self.sum_sq.as_flattened_mut().iter_mut();
        let values = v.as_flattened().iter().zip(shift.as_flattened());
        for ((s, q), (&x, &c)) in sums.zip(squares).zip(values) {
            let u = x - c;
            *s += u;
            *q += u * u;
        }
    }

    fn check(&self) -> f32 {
        self.sum.iter().chain(&self.sum_sq).flatten().sum()
    }
}

/// One lane group's outputs into the moments (out of line, so that the loop over the groups
/// is not vectorised across groups into gathers).
#[inline(never)]
fn lane_group<const DT: usize, const DJ: usize>(
    group: &[[f32; L]],
    (task, joint): (usize, usize),
    phi: &Phi,
    moments: &mut (LaneMoments<DT>, LaneMoments<DJ>, LaneMoments<DJ>),
) {
    let xt = lane_dots::<DT>(group, task, phi);
    let xj = lane_dots::<DJ>(group, joint, phi);
    let mut xm = [[0.0f32; L]; DJ];
    let term = group.get(LMO..LMO + DT * DJ).unwrap_or(&[]);
    for (column, &v) in term.chunks_exact(DJ).zip(&xt) {
        for (o, &lij) in xm.iter_mut().zip(column) {
            *o = madd(*o, lij, v);
        }
    }
    moments.0.add(&xt);
    moments.1.add(&xj);
    moments.2.add(&xm);
}

/// The pass over lane groups: `ensemble` holds E/8 groups of N entries of eight members.
#[inline(never)]
fn by_lanes<const DT: usize, const DJ: usize>(
    size: &Size,
    ensemble: &[[f32; L]],
    phi: &[Phi],
) -> f32 {
    let (n, task, joint) = black_box((size.n, size.task, size.joint));
    let mut moments = (LaneMoments::new(), LaneMoments::new(), LaneMoments::new());
    for (group, phi) in ensemble.chunks_exact(n).zip(phi) {
        lane_group::<DT, DJ>(group, (task, joint), phi, &mut moments);
    }
    moments.0.check() + moments.1.check() + moments.2.check()
}

/// Median nanoseconds of `RUNS` calls of each pass, the two taken in turn (so that both see
/// the same state of a machine whose speed drifts), and the median of the pairs' ratios.
fn time(a: impl Fn() -> f32, b: impl Fn() -> f32) -> [f64; 3] {
    let once = |pass: &dyn Fn() -> f32| {
        let start = Instant::now();
        black_box(pass());
        start.elapsed().as_nanos().max(1) as f64
    };
    let (mut ta, mut tb, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..RUNS {
        let (x, y) = (once(&a), once(&b));
        ta.push(x);
        tb.push(y);
        ratio.push(x / y);
    }
    [ta, tb, ratio].map(|mut v| {
        v.sort_unstable_by(f64::total_cmp);
        v[RUNS / 2]
    })
}

fn run<const DT: usize, const DJ: usize>(size: &Size) {
    // Whole lane groups: E rounded down to a multiple of 8 (the tail would run member-wise).
    let e = size.e / L * L;
    let value = |i: usize| ((i * 7919) % 1000) as f32 * 1e-3;
    let by_member_values: Vec<f32> = (0..e * size.n).map(value).collect();
    // The same values as lane groups: member j's entry i at group j/8, row i, lane j%8.
    let mut lanes = vec![[0.0f32; L]; e / L * size.n];
    for (j, x) in by_member_values.chunks_exact(size.n).enumerate() {
        for (i, &v) in x.iter().enumerate() {
            lanes[(j / L) * size.n + i][j % L] = v;
        }
    }
    let phi: Vec<Phi> = (0..e / L)
        .map(|g| std::array::from_fn(|f| std::array::from_fn(|l| ((g + f + l) % 5) as f32 * 0.1)))
        .collect();
    let member = || by_member::<DT, DJ>(size, &by_member_values, &phi);
    let lane = || by_lanes::<DT, DJ>(size, &lanes, &phi);
    let [member_ns, lane_ns, ratio] = time(member, lane);
    println!(
        "{:<5} N = {}, E = {e}: member after member {member_ns:6.0} ns, lane groups \
         {lane_ns:6.0} ns, paired ratio {ratio:.2}x (check {:.4} / {:.4})",
        size.name,
        size.n,
        member(),
        lane(),
    );
}

fn main() {
    println!("the estimate pass's dots, LMO map and moments, median of {RUNS} passes");
    run::<3, 6>(&Size {
        name: "ur5",
        n: 158,
        task: 2 + 36 + 39,
        joint: 2 + 36 + 39 + 27,
        e: 45,
    });
    run::<6, 7>(&Size {
        name: "iiwa",
        n: 242,
        task: 2 + 84 + 39,
        joint: 2 + 84 + 39 + 54,
        e: 140,
    });
}
