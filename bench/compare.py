#!/usr/bin/env python3
"""Side-by-side speed of one EnKF step: tandem against numpy and filterpy (issue 7).

Run from the workspace root:

    python3 bench/compare.py

For each size (ur5, iiwa, handwriting) this times

* tandem's own f32 step, through `tandem bench` (a model trained on the built-in dataset);
* the same step written as vectorised numpy (ensemble as an E×N array, no Python loop over
  members), in float32 and in float64;
* the same step through filterpy's `EnsembleKalmanFilter` (`predict`/`update` with `fx`/`hx`
  callables, which filterpy calls once per member from Python),

and prints the medians and their ratios to tandem. tandem and numpy are timed in turn, several
rounds of each (`--rounds`), and each ratio is the median of the rounds' own ratios: on a
machine whose speed drifts (a shared VM can move 2x within minutes) only figures taken close
together compare. See bench/README.md for what is and is not comparable.
"""

import os

# tandem's step is single-threaded. On matrices this small BLAS threads only add hand-off cost
# (and on this 2-core machine they would compete with tandem's own figure or with whoever else
# is compiling), so pin them to one unless the caller asked otherwise. This has to happen
# before numpy is imported: OpenBLAS reads it once, at load time.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import gc
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    import filterpy
    from filterpy.kalman import EnsembleKalmanFilter
except ImportError:  # the numpy columns are still worth having without it
    filterpy = None
    EnsembleKalmanFilter = None

ROOT = Path(__file__).resolve().parent.parent

# ---------------------------------------------------------------------------------------------
# Sizes: DESIGN.md §8's, the spaces of configs/{ur5,iiwa,handwriting}.toml with §8's ensemble
# sizes, which tandem's bench is asked for with --ensemble (the shipped iiwa and handwriting
# configs leave E at their number of training demos, 120 and 80). tandem reports the N, E, M of
# the model it actually trained, and main() checks them against these, so a config change
# cannot silently make the columns compare different filters.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Space:
    role: str  # "observed", "task" or "joint"
    dofs: int
    basis: int  # number of Gaussians, centres evenly spaced on [0, 1]
    width: float  # their variance h


@dataclass(frozen=True)
class Size:
    name: str
    members: int  # E
    spaces: tuple  # in state order
    lmo_order: int  # o


SIZES = (
    Size("ur5", 45, (Space("observed", 3, 13, 0.01), Space("task", 3, 9, 0.01),
                     Space("joint", 6, 9, 0.04)), 2),
    Size("iiwa", 140, (Space("observed", 3, 13, 0.01), Space("task", 6, 9, 0.01),
                       Space("joint", 7, 9, 0.04)), 2),
    Size("handwriting", 100, (Space("observed", 1, 9, 0.01), Space("task", 1, 9, 0.01),
                             Space("joint", 1, 9, 0.04)), 2),
)

# tandem's bench replays a 400-sample mean trajectory and restarts the filter at its end, so the
# phase sweeps [0, 1] instead of sitting clamped at 1. The Python loops do the same.
EPISODE = 400


class Layout:
    """Where everything sits in a member's state x = [δ, δ̇, ℓ, w] (core/src/layout.rs)."""

    def __init__(self, size):
        self.size = size
        role = {s.role: s for s in size.spaces}
        self.task, self.joint = role.get("task"), role.get("joint")
        self.dt = self.task.dofs if self.task else 0
        self.dj = self.joint.dofs if self.joint else 0
        self.order = size.lmo_order if (self.task and self.joint) else 0
        self.term = self.dj * self.dt  # entries of one LMO term, column-major dj×dt
        offset = 2 + self.order * self.term
        self.offsets = []
        for s in size.spaces:
            self.offsets.append(offset)
            offset += s.dofs * s.basis
        self.n = offset
        self.e = size.members
        self.observed = [(g, s) for g, s in enumerate(size.spaces) if s.role == "observed"]
        self.m = sum(s.dofs for _, s in self.observed)

    def lmo_slice(self, k):
        start = 2 + k * self.term
        return slice(start, start + self.term)

    def weights_slice(self, g):
        s = self.size.spaces[g]
        return slice(self.offsets[g], self.offsets[g] + s.dofs * s.basis)

    def index(self, role):
        return next(g for g, s in enumerate(self.size.spaces) if s.role == role)


# ---------------------------------------------------------------------------------------------
# A synthetic ensemble. tandem times a model trained on its built-in dataset; the Python side
# has no decoder for the .tdm file, and it does not need one: every operation in the step has a
# cost fixed by N, E and M, not by the values (no iteration counts, no data-dependent branches;
# the basis values stay far above the float32 denormal range). What the values must get right
# is only that the filter stays well-posed for thousands of steps: a spread ensemble, phase
# velocities that sweep [0, 1] in about EPISODE samples, and S comfortably positive definite.
# ---------------------------------------------------------------------------------------------


@dataclass
class Problem:
    layout: Layout
    x0: np.ndarray  # E×N float64 initial ensemble
    ys: np.ndarray  # EPISODE×M float64 observations
    q: float  # sd of the phase-velocity random walk per sample
    vmin: float
    vmax: float
    r: np.ndarray  # M measurement variances


def basis_values(phase, count, width, dtype=np.float64):
    """φ_b(δ) = exp(−(δ − c_b)² / 2h) for each phase (shape (..., count))."""
    centres = np.linspace(0.0, 1.0, count, dtype=dtype)
    u = np.asarray(phase, dtype=dtype)[..., None] - centres
    return np.exp(dtype(-0.5 / width) * u * u)


def make_problem(size, seed=2023):
    lay = Layout(size)
    rng = np.random.default_rng(seed)
    e, n = lay.e, lay.n
    x = np.zeros((e, n))
    # Demos of different speeds: δ̇ within ±20 % of one sweep per episode.
    x[:, 1] = rng.uniform(0.8, 1.2, e) / (EPISODE - 1)
    for k in range(lay.order):
        x[:, lay.lmo_slice(k)] = rng.normal(0.0, 0.3 / (k + 1), (e, lay.term))
    for g, s in enumerate(size.spaces):
        # Member-to-member spread around a shared trajectory, as fitted demos would have.
        common = rng.normal(0.0, 1.0, s.dofs * s.basis)
        x[:, lay.weights_slice(g)] = common + rng.normal(0.0, 0.1, (e, s.dofs * s.basis))
    # The observations: the ensemble-mean trajectory of the observed spaces (what tandem's
    # bench feeds its filter too).
    phases = np.arange(EPISODE) / (EPISODE - 1)
    ys = []
    for g, s in lay.observed:
        w = x[:, lay.weights_slice(g)].mean(axis=0).reshape(s.dofs, s.basis)
        ys.append(basis_values(phases, s.basis, s.width) @ w.T)
    ys = np.concatenate(ys, axis=1)
    mean_v = x[:, 1].mean()
    # As the config defaults: sd 0.2·δ̇̄/√T̄ per sample, δ̇ kept within [0.5·slowest, 2·fastest].
    q = 0.2 * mean_v / np.sqrt(EPISODE)
    return Problem(lay, x, ys, q, 0.5 * x[:, 1].min(), 2.0 * x[:, 1].max(),
                   np.full(lay.m, 1e-3))


# ---------------------------------------------------------------------------------------------
# The step in vectorised numpy, following core/src/filter.rs: `predict`, then `update_masked`
# with every dof present, then `estimate` (diagonal fusion, no gate: the config defaults).
# ---------------------------------------------------------------------------------------------


class StepError(RuntimeError):
    """The update refused the sample (tandem's Collapsed / NotPositiveDefinite / Overflow)."""


# tandem's bound on |K ν| before it applies an update (Real::LIMIT); the check costs a max over
# the gain and is part of the step, so it is done here too.
LIMIT = {np.float32: 1e30, np.float64: 1e200}


class NumpyEnKF:
    def __init__(self, problem, dtype, seed=7, q=None):
        self.lay = lay = problem.layout
        self.dtype = dt = dtype
        self.rng = np.random.default_rng(seed)
        # Every constant is cast once here: a float64 scalar in a float32 expression would
        # promote the whole intermediate to float64 and time the wrong precision.
        self.q = dt(problem.q if q is None else q)
        self.vmin, self.vmax = dt(problem.vmin), dt(problem.vmax)
        self.r = np.diag(problem.r).astype(dt)
        self.sd = np.sqrt(problem.r).astype(dt)
        self.inv_e = dt(1.0 / lay.e)
        self.inv_e1 = dt(1.0 / (lay.e - 1))
        self.limit = dt(LIMIT[dt])
        self.zero, self.one = dt(0.0), dt(1.0)
        # Per space: centres, −1/2h and the (E, D, B) view shape of its weights.
        self.basis = {}
        for g, s in enumerate(lay.size.spaces):
            self.basis[g] = (np.linspace(0.0, 1.0, s.basis, dtype=dt), dt(-0.5 / s.width),
                             lay.weights_slice(g), (lay.e, s.dofs, s.basis))
        self.taylor = [(lay.lmo_slice(k), [lay.lmo_slice(k + i) for i in range(1, lay.order - k)])
                       for k in range(lay.order)]
        self.task_g = lay.index("task") if lay.task else None
        self.joint_g = lay.index("joint") if lay.joint else None

    def space_values(self, x, g, phase):
        """Every member's values of space g at its own phase: (E, D)."""
        centres, scale, sl, shape = self.basis[g]
        u = phase[:, None] - centres
        phi = np.exp(scale * u * u)  # (E, B)
        w = x[:, sl].reshape(shape)  # (E, D, B), a view
        return np.einsum("edb,eb->ed", w, phi)

    def moments(self, a):
        """Mean and unbiased variance over the members (axis 0)."""
        # By hand rather than a.mean()/a.var(): on arrays this small the generic methods' own
        # bookkeeping costs more than the arithmetic, and a fair numpy column should not pay it.
        mean = a.sum(axis=0) * self.inv_e
        d = a - mean
        return mean, (d * d).sum(axis=0) * self.inv_e1

    def predict(self, x):
        phase = x[:, 0].copy()
        # (np.clip does the same but, on vectors this short, at twice the cost of the pair.)
        nxt = np.minimum(np.maximum(phase + x[:, 1], self.zero), self.one)
        x[:, 0] = nxt
        v = x[:, 1]  # a view: the walk and its clamp write the ensemble in place
        v += self.q * self.rng.standard_normal(self.lay.e, dtype=self.dtype)
        np.maximum(v, self.vmin, out=v)
        np.minimum(v, self.vmax, out=v)
        # LMO Taylor step over the (clamped) phase advance, lowest term first: term k reads only
        # the higher terms, which are still the old values (core/src/lmo.rs).
        step = nxt - phase
        for target, higher in self.taylor:
            coeff = np.ones_like(step)
            for i, h in enumerate(higher, start=1):
                coeff = coeff * step / self.dtype(i)
                x[:, target] += coeff[:, None] * x[:, h]

    def update(self, x, y):
        lay = self.lay
        phase = x[:, 0]
        h = np.concatenate([self.space_values(x, g, phase) for g, _ in lay.observed], axis=1)
        mean = h.sum(axis=0) * self.inv_e
        ha = h - mean  # HA, (E, M)
        hh = ha.T @ ha
        if not hh.trace() > 0:
            raise StepError("collapsed")
        s = hh * self.inv_e1 + self.r
        try:
            chol = np.linalg.cholesky(s)
        except np.linalg.LinAlgError as err:
            raise StepError("S not positive definite") from err
        # Cross-covariance relative to the first member, as tandem does (its comment: the
        # leftover Σ HA_j · x̄ of an uncentred X costs float32 gains 1e-3 relative error).
        ct = (ha.T @ (x - x[0])) * self.inv_e1  # (M, N)
        # Kᵀ = L⁻ᵀ L⁻¹ Cᵀ and the innovation test ‖L⁻¹ ν̄‖². numpy has no triangular solve, and
        # np.linalg.solve on an M×M system costs about three times inverting the M×M factor, so
        # the factor is inverted once and applied by matmul.
        li = np.linalg.inv(chol)
        z = li @ (y - mean)
        nis = z @ z
        kt = li.T @ (li @ ct)  # (M, N)
        # Perturbed innovations ν_j = y + ε_j − h(x_j), ε_j ~ N(0, R).
        nu = y + self.sd * self.rng.standard_normal((lay.e, lay.m), dtype=self.dtype) - h
        gain_max = np.abs(kt).max()
        if not (np.isfinite(gain_max) and gain_max * np.abs(nu).max() * lay.m < self.limit):
            raise StepError("overflow")
        x += nu @ kt
        # δ and δ̇ back into their ranges, as after the predict (tandem clamps after both).
        np.minimum(np.maximum(x[:, 0], self.zero, out=x[:, 0]), self.one, out=x[:, 0])
        np.minimum(np.maximum(x[:, 1], self.vmin, out=x[:, 1]), self.vmax, out=x[:, 1])
        return kt, nis

    def estimate(self, x):
        phase = x[:, 0]
        p_mean, p_var = self.moments(phase)
        out = {"phase": p_mean, "phase_var": p_var, "phase_velocity": x[:, 1].sum() * self.inv_e}
        lay = self.lay
        if self.task_g is not None:
            xt = self.space_values(x, self.task_g, phase)
            out["task"] = self.moments(xt)
        if self.joint_g is not None:
            xj = self.space_values(x, self.joint_g, phase)
            joint = self.moments(xj)
            out["joint"] = out["fused"] = joint
        if lay.order > 0:
            # ξ^J* = L ξ^T per member, L the first LMO term (dj×dt column-major, so each row
            # of this (E, dt, dj) view is one column of L).
            l = x[:, lay.lmo_slice(0)].reshape(lay.e, lay.dt, lay.dj)
            xm = np.einsum("eci,ec->ei", l, xt)
            mapped = self.moments(xm)
            out["mapped"] = mapped
            out["fused"] = fuse(joint, mapped)
        return out

    def step(self, x, y):
        self.predict(x)
        _, nis = self.update(x, y)
        out = self.estimate(x)
        out["nis"] = nis
        return out


def fuse(joint, mapped):
    """eq. 7 per joint: each mean weighted by the other's variance (core/src/fusion.rs)."""
    (m, v), (ms, vs) = joint, mapped
    total = v + vs
    ok = total > 0
    safe = np.where(ok, total, 1)
    mean = np.where(ok, (ms * v + m * vs) / safe, (m + ms) * 0.5)
    var = np.where(ok, v * vs / safe, 0)
    return mean, var


# ---------------------------------------------------------------------------------------------
# The same step through filterpy. fx and hx see one member at a time, which is filterpy's design
# (and the point of the column). The phase-velocity noise is drawn inside fx so that δ̇ is
# clamped after the walk as tandem clamps it; filterpy's Q is therefore zero, but its predict
# still draws an N-dimensional N(0, Q) sample and forms the N×N covariance P every call, and its
# update forms P − K S Kᵀ: that is the library's cost, and it is timed as it comes. Its gain goes
# through `kf.inv`, which is set to a Cholesky-based inverse to match tandem's factorisation.
# The outputs come from the numpy `estimate` on filterpy's ensemble, so the column differs from
# the float64 numpy one only in predict and update.
# ---------------------------------------------------------------------------------------------


def cholesky_inverse(s):
    li = np.linalg.inv(np.linalg.cholesky(s))
    return li.T @ li


class FilterpyEnKF:
    def __init__(self, problem, seed=11, q=None):
        lay = self.lay = problem.layout
        rng = np.random.default_rng(seed)
        q = problem.q if q is None else q
        vmin, vmax = problem.vmin, problem.vmax
        taylor = [(lay.lmo_slice(k), [lay.lmo_slice(k + i) for i in range(1, lay.order - k)])
                  for k in range(lay.order)]
        observed = [(np.linspace(0.0, 1.0, s.basis), -0.5 / s.width, lay.weights_slice(g),
                     (s.dofs, s.basis)) for g, s in lay.observed]

        def fx(x, dt):
            phase = x[0]
            nxt = min(max(phase + x[1], 0.0), 1.0)
            x[0] = nxt
            x[1] = min(max(x[1] + q * rng.standard_normal(), vmin), vmax)
            step = nxt - phase
            for target, higher in taylor:
                coeff = 1.0
                for i, h in enumerate(higher, start=1):
                    coeff = coeff * step / i
                    x[target] += coeff * x[h]
            return x

        def hx(x):
            parts = []
            for centres, scale, sl, shape in observed:
                u = x[0] - centres
                parts.append(x[sl].reshape(shape) @ np.exp(scale * u * u))
            return np.concatenate(parts)

        self.x0 = problem.x0
        self.kf = EnsembleKalmanFilter(x=problem.x0.mean(axis=0), P=np.eye(lay.n), dim_z=lay.m,
                                       dt=1.0, N=lay.e, hx=hx, fx=fx)
        self.kf.Q = np.zeros((lay.n, lay.n))
        self.kf.R = np.diag(problem.r)
        self.kf.inv = cholesky_inverse
        self.reset()
        # The outputs are the same vectorised code as the float64 numpy column.
        self.outputs = NumpyEnKF(problem, np.float64)

    def reset(self):
        # filterpy draws its ensemble from N(x, P); overwrite it with the shared one.
        self.kf.sigmas = self.x0.copy()
        self.kf.x = self.x0.mean(axis=0)

    def step(self, y):
        self.kf.predict()
        self.kf.update(y)
        return self.outputs.estimate(self.kf.sigmas)


# ---------------------------------------------------------------------------------------------
# Self-check: before timing anything, make sure the two Python filters compute the same step,
# so a fast column cannot be fast because it is wrong. With the velocity walk off, predict is
# deterministic; the gain is computed before filterpy draws its ε, so it can be compared too.
# ---------------------------------------------------------------------------------------------


def self_check(problem):
    lay = problem.layout
    ours = NumpyEnKF(problem, np.float64, q=0.0)
    x = problem.x0.copy()
    for _ in range(3):  # off phase 0, where the clamp would hide a wrong advance
        ours.predict(x)
    theirs = FilterpyEnKF(problem, q=0.0)
    for _ in range(3):
        theirs.kf.predict()
    worst = {"predict": np.abs(theirs.kf.sigmas - x).max() / np.abs(x).max()}
    y = problem.ys[3]
    kt, _ = ours.update(x.copy(), y)
    theirs.kf.update(y)
    worst["gain"] = np.abs(theirs.kf.K.T - kt).max() / np.abs(kt).max()
    h_ours = np.concatenate([ours.space_values(x, g, x[:, 0]) for g, _ in lay.observed], axis=1)
    h_theirs = np.array([theirs.kf.hx(row) for row in x])
    worst["h"] = np.abs(h_ours - h_theirs).max() / np.abs(h_ours).max()
    bad = {k: v for k, v in worst.items() if not v < 1e-9}
    if bad:
        raise SystemExit(f"{lay.size.name}: numpy and filterpy steps disagree: {bad}")
    return worst


# ---------------------------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------------------------

WARMUP = 20


def median_us(step, reset, ys, steps):
    """Median of `steps` individually timed calls of step(y), in µs, as tandem reports it.

    The filter restarts every EPISODE samples (untimed), like tandem's bench. The cyclic garbage
    collector is off while timing, as timeit does: tandem's step allocates nothing, and a
    collection landing inside one call says nothing about the step.
    """
    times = []
    k = 0
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        for i in range(WARMUP + steps):
            if k == EPISODE:
                reset()
                k = 0
            start = time.perf_counter()
            step(ys[k])
            elapsed = time.perf_counter() - start
            if i >= WARMUP:
                times.append(elapsed)
            k += 1
    finally:
        if gc_was_on:
            gc.enable()
    return statistics.median(times) * 1e6


def time_numpy(problem, dtype, steps):
    f = NumpyEnKF(problem, dtype)
    ys = problem.ys.astype(dtype)
    x = problem.x0.astype(dtype)

    def reset():
        x[...] = problem.x0

    return median_us(lambda y: f.step(x, y), reset, ys, steps)


def time_filterpy(problem, steps):
    f = FilterpyEnKF(problem)
    return median_us(f.step, f.reset, problem.ys, steps)


def time_tandem(name, members, steps):
    """tandem's own median step, from `tandem bench` (trains on the built-in dataset first, with
    E = `members`)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"{name}.json"
        cmd = ["cargo", "run", "--release", "-q", "-p", "tandem-host", "--", "bench",
               "--config", name, "--ensemble", str(members), "--steps", str(steps),
               "--json", str(out)]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
        return json.loads(out.read_text())


# ---------------------------------------------------------------------------------------------


def fmt(v, width, digits=1):
    return f"{'–':>{width}}" if v is None else f"{v:>{width}.{digits}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="numpy steps timed (default 2000)")
    ap.add_argument("--filterpy-steps", type=int, default=300,
                    help="filterpy steps timed (default 300; it is slow)")
    ap.add_argument("--tandem-steps", type=int, default=20000,
                    help="steps for `tandem bench` (default 20000)")
    ap.add_argument("--sizes", nargs="+", choices=[s.name for s in SIZES],
                    default=[s.name for s in SIZES])
    ap.add_argument("--no-tandem", action="store_true", help="skip cargo (no ratios)")
    ap.add_argument("--no-filterpy", action="store_true", help="skip filterpy")
    ap.add_argument("--rounds", type=int, default=5,
                    help="rounds of tandem then numpy f32 and f64 per size, back to back; the "
                    "ratios are the medians of the rounds' own ratios (default 5)")
    args = ap.parse_args()
    if args.rounds < 1:
        raise SystemExit("--rounds must be at least 1")
    use_filterpy = not args.no_filterpy
    if use_filterpy and EnsembleKalmanFilter is None:
        raise SystemExit("filterpy is not installed: python3 -m pip install -r "
                         "bench/requirements.txt (or pass --no-filterpy)")

    load_before = os.getloadavg()
    print(f"python {platform.python_version()}, numpy {np.__version__}"
          + (f", filterpy {filterpy.__version__}" if use_filterpy else "")
          + f"; OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; "
          f"{os.cpu_count()} CPUs; load average {load_before[0]:.2f}")
    print(f"medians: tandem over {args.tandem_steps} steps, numpy over {args.steps}, "
          f"filterpy over {args.filterpy_steps}; tandem and numpy in {args.rounds} rounds, "
          "each of their columns the median over the rounds\n")

    rows, notes = [], []
    for size in (s for s in SIZES if s.name in args.sizes):
        problem = make_problem(size)
        lay = problem.layout
        print(f"{size.name}: N={lay.n} E={lay.e} M={lay.m} ...", end="", flush=True)
        if use_filterpy:
            self_check(problem)
        row = {"size": size, "n": lay.n, "e": lay.e, "m": lay.m}
        # Each round: tandem, then numpy in both precisions, back to back, so that a round's
        # ratios compare figures the machine gave at about the same time.
        rounds = []
        for _ in range(args.rounds):
            r = {}
            if not args.no_tandem:
                t = time_tandem(size.name, size.members, args.tandem_steps)
                r["tandem"] = t["step_us"]
                theirs = (t["n"], t["e"], t["m"])
                if theirs != (lay.n, lay.e, lay.m) and not rounds:
                    notes.append(f"{size.name}: tandem's model has N, E, M = {theirs}, the "
                                 f"script uses {(lay.n, lay.e, lay.m)}: the columns are NOT "
                                 "like for like")
                if t.get("scalar") != "f32" and not rounds:
                    notes.append(f"{size.name}: tandem timed {t.get('scalar')}, not f32")
            r["np32"] = time_numpy(problem, np.float32, args.steps)
            r["np64"] = time_numpy(problem, np.float64, args.steps)
            rounds.append(r)
        for key in ("tandem", "np32", "np64"):
            if key in rounds[0]:
                row[key] = statistics.median(r[key] for r in rounds)
                row[f"{key}_best"] = min(r[key] for r in rounds)
        if "tandem" in row:
            for key in ("np32", "np64"):
                per_round = [r[key] / r["tandem"] for r in rounds]
                row[f"{key}_ratio"] = statistics.median(per_round)
                row[f"{key}_range"] = (min(per_round), max(per_round))
        row["fp"] = time_filterpy(problem, args.filterpy_steps) if use_filterpy else None
        rows.append(row)
        print(" done", flush=True)

    load_after = os.getloadavg()
    print()
    head = (f"{'size':<12} {'N':>4} {'E':>4} {'M':>2} {'tandem f32 µs':>14} "
            f"{'numpy f32 µs':>13} {'numpy f64 µs':>13} {'filterpy µs':>12} "
            f"{'np32/tandem':>12} {'(rounds)':>13} {'np64/tandem':>12} "
            f"{'filterpy/tandem':>16}")
    print(head)
    print("-" * len(head))
    for r in rows:
        t = r.get("tandem")
        spread = r.get("np32_range")
        spread = f"{spread[0]:.1f}–{spread[1]:.1f}" if spread else "–"
        fp = None if (t is None or r["fp"] is None) else r["fp"] / t
        print(f"{r['size'].name:<12} {r['n']:>4} {r['e']:>4} {r['m']:>2} {fmt(t, 14, 2)} "
              f"{fmt(r['np32'], 13)} {fmt(r['np64'], 13)} {fmt(r['fp'], 12, 0)} "
              f"{fmt(r.get('np32_ratio'), 12)} {spread:>13} {fmt(r.get('np64_ratio'), 12)} "
              f"{fmt(fp, 16, 0)}")
    print()
    if not args.no_tandem:
        print("np32/tandem and np64/tandem: the median of the rounds' own ratios (not the "
              "ratio of the columns' medians), (rounds) the lowest and highest of np32's"
              + (";\nfilterpy/tandem: filterpy's one run over the median tandem figure."
                 if use_filterpy else "."))
        # Each side's fastest round: what the machine gives with nothing in the way, which on
        # a machine that slows down now and then is the steadier figure of the two.
        print("\nfastest rounds:")
        for r in rows:
            print(f"  {r['size'].name:<12} tandem {r['tandem_best']:.2f} µs, numpy f32 "
                  f"{r['np32_best']:.1f} µs, f64 {r['np64_best']:.1f} µs: "
                  f"np32/tandem {r['np32_best'] / r['tandem_best']:.1f}, "
                  f"np64/tandem {r['np64_best'] / r['tandem_best']:.1f}")
    if not args.no_tandem and not notes:
        print("N, E, M of every tandem model match the script's sizes.")
    for n in notes:
        print("WARNING:", n)
    print(f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after"
          + (f" (close to or above the {os.cpu_count()} CPUs: other work was running, so the "
             "timings are noisy)"
             if max(load_before[0], load_after[0]) > (os.cpu_count() or 1) * 0.75 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
