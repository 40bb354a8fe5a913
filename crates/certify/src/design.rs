//! Gains designed for a sampled (modem) channel (docs/certification.md §18.1): a search
//! over (α, β[, γ]) that minimises either the exact mean-square spectral radius ρ of
//! [`SampledProblem::verdict`] or the steady formation error to a leader turning on a
//! circle, subject to ρ ≤ a bound. Plain numbers only (`certify::scenario` builds the
//! problem, the caller the [`Helix`]).
//!
//! **The steady error** [D1]. A leader on a circle of radius R at rate ω (per horizontal
//! axis p₀(t) = Re(R e^{iωt}); a constant dive rate forces nothing) adds to the per-cycle
//! error system of §18 the leader's own motion over the cycle, the same for every
//! follower (the error is against the leader's slot):
//!
//! ```text
//! e_i(E_{j+1}) = e_i + T ė_i + T²/2 U_{i,j} − Δp_j,   ė_i(E_{j+1}) = ė_i + T U_{i,j} − Δv_j
//! Δp_j = Re(R (e^{iθ} − 1 − iθ) e^{iθj}),   Δv_j = Re(iωR (e^{iθ} − 1) e^{iθj}),   θ = ωT
//! ```
//!
//! (U only sees differences of errors, so the leader's motion enters nowhere else.) The
//! first moment with the Gilbert–Elliott states as Markov mode, q_j(g) = E[z_j 1{g_j = g}],
//! obeys q_{j+1}(g') = Σ_g p(g, g') Ā_g q_j(g) + π(g') b w_j exactly (δ_j given g_j is
//! independent of z_j; π the stationary GE law), so its periodic steady state is
//! q̂ = (e^{iθ} I − 𝒜)⁻¹ (π ⊗ b ŵ) and E[z_j] = Re(Σ_g q̂(g) e^{iθj}). Between epochs
//! E[e(E_j + s)] = ê + s ê_v + s²/2 Û − R(e^{iωs} − 1 − iωs), Û = (ê_v (e^{iθ} − 1) + ŵ_v)/T.
//! The two horizontal axes are the same phasor a quarter turn apart, so the horizontal
//! error of the mean has the constant norm |ê(s)| at phase s of every cycle; [`steady_error`]
//! reports its RMS over s ∈ [0, T) (the simulation's `steady_state_error` is an RMS over
//! a window of whole cycles). Lossless TDMA is deterministic: this is the error itself.
//! With random losses it is the error *of the mean*, a lower bound on the RMS error
//! (E|e|² ≥ |E e|²), not the RMS error.

use nalgebra::{Complex, DMatrix, DVector};

use crate::sampled::{LawForm, SampledError, SampledProblem, SampledVerdict};

/// The leader's horizontal circle.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Helix {
    /// R, m.
    pub radius: f64,
    /// ω, rad/s.
    pub angular_rate: f64,
}

/// The steady error of the mean to the turning leader [D1].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SteadyError {
    /// Per follower (1..=N in order): RMS over the cycle of |E e_i|, m.
    pub rms: Vec<f64>,
    /// Per follower: |E e_i| at the epochs, m.
    pub at_epochs: Vec<f64>,
    /// The largest of `rms`, m.
    pub worst: f64,
    /// True when nothing is random (every fate 0 or 1, no bursts): the error itself.
    pub deterministic: bool,
}

/// What to minimise.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// ρ of the second-moment operator.
    Radius,
    /// The worst follower's steady error [D1] to `helix`, over gains with ρ ≤ `max_radius`.
    SteadyError { helix: Helix, max_radius: f64 },
}

/// The search (docs §18.1): a log grid over α T² and β T (and γ linear in [0, γ_max]
/// for the PD law), then Nelder–Mead in (ln α, ln β, γ) from the best `starts` grid
/// points, every point clamped to the bounds; at most `max_evaluations` in all.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DesignOptions {
    pub objective: Objective,
    /// Grid points per axis of α and β (≥ 2).
    pub grid: usize,
    /// Grid points of γ in [0, γ_max] (PD law; ≥ 1, 1 = γ ≡ 0).
    pub gamma_grid: usize,
    /// (lo, hi) of α T² and β T (dimensionless: the per-cycle gains of §18's closed form).
    pub alpha_t2: (f64, f64),
    pub beta_t: (f64, f64),
    pub gamma_max: f64,
    pub starts: usize,
    pub max_evaluations: usize,
}

impl DesignOptions {
    pub fn new(objective: Objective) -> Self {
        DesignOptions {
            objective,
            grid: 9,
            gamma_grid: 4,
            alpha_t2: (1e-4, 1.0),
            beta_t: (1e-3, 10.0),
            gamma_max: 0.9,
            starts: 3,
            max_evaluations: 600,
        }
    }
}

/// A designed point: gains, their verdict, the objective, and the cost of the search.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Design {
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
    pub verdict: SampledVerdict,
    /// The steady error at the designed gains (when a helix was given).
    pub steady: Option<SteadyError>,
    /// The objective's value: ρ, or the worst steady error (m).
    pub objective_value: f64,
    pub evaluations: usize,
    pub seconds: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DesignError {
    #[error(transparent)]
    Sampled(#[from] SampledError),
    #[error("{what} = {value} is not {want}")]
    BadOption { what: &'static str, value: f64, want: &'static str },
    #[error("the first-moment system has dimension {dim} (> {MAX_MEAN}): {links} bursty links give 2^{links} Gilbert–Elliott modes; drop the burst losses or use the radius objective")]
    TooLarge { dim: usize, links: usize },
    #[error("the mean error system is not stable at these gains (ρ of its first-moment operator {0:.6} ≥ 1): no steady state")]
    MeanUnstable(f64),
    #[error("no gains found with ρ < 1 (best ρ = {radius:.6} at α = {alpha:.4e}, β = {beta:.4e}, γ = {gamma:.4}): nothing is returned as designed; the channel delivers too little for this law")]
    NotStable { radius: f64, alpha: f64, beta: f64, gamma: f64 },
    #[error(
        "no gains found with ρ ≤ {bound} (smallest ρ found {radius:.6}): raise the bound or design for the radius"
    )]
    Infeasible { bound: f64, radius: f64 },
}

/// Largest first-moment system (GE modes × states) solved densely.
pub const MAX_MEAN: usize = 2048;

/// [D1]: the steady error of the mean to `helix`, `samples` points per cycle.
pub fn steady_error(p: &SampledProblem, helix: Helix, samples: usize) -> Result<SteadyError, DesignError> {
    p.validate()?;
    let stable = p.verdict()?.mean_square_stable;
    steady_error_of(p, helix, samples, stable)
}

/// [`steady_error`] with the mean-square verdict already known.
fn steady_error_of(
    p: &SampledProblem,
    helix: Helix,
    samples: usize,
    mean_square_stable: bool,
) -> Result<SteadyError, DesignError> {
    if !(helix.radius.is_finite() && helix.radius >= 0.0 && helix.angular_rate.is_finite()) {
        return Err(DesignError::BadOption { what: "helix", value: helix.radius, want: "finite, radius ≥ 0" });
    }
    if samples == 0 {
        return Err(DesignError::BadOption { what: "samples", value: 0.0, want: "≥ 1" });
    }
    let (a0, al) = p.cycle_matrices();
    let n = a0.nrows();
    let d = p.states_per_follower();
    let links = p.links.len();
    let arr = &p.arrivals;
    let bursty = if arr.burst.is_some() { links } else { 0 };
    let modes = 1usize << bursty.min(20);
    if bursty > 20 || modes * n > MAX_MEAN {
        return Err(DesignError::TooLarge { dim: modes.saturating_mul(n), links: bursty });
    }
    // Stationary probability that a link's chain is bad, and the mode law.
    let pi_bad = match arr.burst {
        None => 0.0,
        Some(b) => {
            let s = b.good_to_bad + b.bad_to_good;
            if s <= 0.0 {
                return Err(DesignError::BadOption {
                    what: "good_to_bad + bad_to_good",
                    value: s,
                    want: "> 0 (a chain that never moves has no stationary law)",
                });
            }
            b.good_to_bad / s
        }
    };
    let bit = |h: usize, k: usize| (h >> k) & 1 == 1;
    let pi: Vec<f64> =
        (0..modes).map(|h| (0..bursty).map(|k| if bit(h, k) { pi_bad } else { 1.0 - pi_bad }).product()).collect();
    let mean_a = |h: usize| {
        let mut m = a0.clone();
        for (l, a) in al.iter().enumerate() {
            let loss = match arr.burst {
                None => 0.0,
                Some(b) => {
                    if bit(h, l) {
                        b.loss_bad
                    } else {
                        b.loss_good
                    }
                }
            };
            m += a * (arr.pass[l] * (1.0 - loss));
        }
        m
    };
    let trans = |h: usize, h2: usize| -> f64 {
        match arr.burst {
            None => 1.0,
            Some(b) => (0..bursty)
                .map(|k| {
                    let flip = if bit(h, k) { b.bad_to_good } else { b.good_to_bad };
                    if bit(h, k) == bit(h2, k) {
                        1.0 - flip
                    } else {
                        flip
                    }
                })
                .product(),
        }
    };
    let dim = modes * n;
    let mut big = DMatrix::<f64>::zeros(dim, dim);
    for h in 0..modes {
        let m = mean_a(h);
        for h2 in 0..modes {
            let t = trans(h, h2);
            if t != 0.0 {
                big.view_mut((h2 * n, h * n), (n, n)).copy_from(&(&m * t));
            }
        }
    }
    // Mean-square stability implies stability of the mean (Costa, Fragoso & Marques
    // 2005, Prop. 3.6): the cheap, reliable test first; only otherwise the first-moment
    // operator's own radius (its Schur form does not always converge at a few hundred
    // dimensions: it is then an error, not a guess).
    if !mean_square_stable {
        let rho_mean = crate::sampled::spectral_radius(&big)?;
        if rho_mean >= 1.0 {
            return Err(DesignError::MeanUnstable(rho_mean));
        }
    }
    let (t, r, w) = (p.cycle, helix.radius, helix.angular_rate);
    let theta = w * t;
    let ei = |x: f64| Complex::new(x.cos(), x.sin());
    let i = Complex::new(0.0, 1.0);
    let w_p = (ei(theta) - 1.0 - i * theta) * r;
    let w_v = i * w * (ei(theta) - 1.0) * r;
    let mut rhs = DVector::<Complex<f64>>::zeros(dim);
    for h in 0..modes {
        for f in 0..p.followers {
            rhs[h * n + d * f] = -w_p * pi[h];
            rhs[h * n + d * f + 1] = -w_v * pi[h];
        }
    }
    let lhs = DMatrix::<Complex<f64>>::from_fn(dim, dim, |a, b| {
        let z = if a == b { ei(theta) } else { Complex::new(0.0, 0.0) };
        z - Complex::new(big[(a, b)], 0.0)
    });
    let q = lhs.lu().solve(&rhs).ok_or(DesignError::MeanUnstable(1.0))?;
    let mut z = DVector::<Complex<f64>>::zeros(n);
    for h in 0..modes {
        z += q.rows(h * n, n);
    }
    let mut rms = Vec::with_capacity(p.followers);
    let mut at_epochs = Vec::with_capacity(p.followers);
    for f in 0..p.followers {
        let (e, v) = (z[d * f], z[d * f + 1]);
        let u = (v * (ei(theta) - 1.0) + w_v) / t;
        let mut sq = 0.0;
        for k in 0..samples {
            let s = t * k as f64 / samples as f64;
            let x = e + v * s + u * (0.5 * s * s) - (ei(w * s) - 1.0 - i * (w * s)) * r;
            sq += x.norm_sqr();
        }
        rms.push((sq / samples as f64).sqrt());
        at_epochs.push(e.norm());
    }
    let deterministic = arr.burst.is_none() && arr.pass.iter().all(|&q| q == 0.0 || q == 1.0);
    let worst = rms.iter().cloned().fold(0.0, f64::max);
    Ok(SteadyError { rms, at_epochs, worst, deterministic })
}

/// Points of the steady error per cycle used by the design (the simulation's control
/// period is T/400 for the shipped 20 s cycle).
pub const SAMPLES: usize = 400;

struct Search<'a> {
    base: &'a SampledProblem,
    objective: Objective,
    with_gamma: bool,
    lo: Vec<f64>,
    hi: Vec<f64>,
    evaluations: usize,
    max_evaluations: usize,
    /// Smallest ρ seen, with its gains (for the refusal).
    best_radius: (f64, [f64; 3]),
}

impl Search<'_> {
    fn gains(&self, x: &[f64]) -> [f64; 3] {
        [x[0].exp(), x[1].exp(), if self.with_gamma { x[2] } else { 0.0 }]
    }

    fn clamp(&self, x: &mut [f64]) {
        for (k, v) in x.iter_mut().enumerate() {
            *v = v.clamp(self.lo[k], self.hi[k]);
        }
    }

    fn problem(&self, g: [f64; 3]) -> SampledProblem {
        SampledProblem { alpha: g[0], beta: g[1], gamma: g[2], ..self.base.clone() }
    }

    /// The objective at x; a point beyond the radius bound costs 10⁹ + ρ (ordered by ρ,
    /// above every feasible value, so the search walks back into the feasible set).
    fn eval(&mut self, x: &[f64]) -> Result<f64, DesignError> {
        self.evaluations += 1;
        let g = self.gains(x);
        let p = self.problem(g);
        let rho = p.verdict()?.radius;
        if rho < self.best_radius.0 {
            self.best_radius = (rho, g);
        }
        Ok(match self.objective {
            Objective::Radius => rho,
            Objective::SteadyError { helix, max_radius } => {
                if rho > max_radius {
                    1e9 + rho
                } else {
                    match steady_error_of(&p, helix, SAMPLES, rho < 1.0) {
                        Ok(e) => e.worst,
                        Err(DesignError::MeanUnstable(_)) => 1e9 + rho,
                        Err(e) => return Err(e),
                    }
                }
            }
        })
    }

    /// Nelder–Mead (standard coefficients 1, 2, ½, ½) from x0 with initial steps `step`.
    fn nelder_mead(
        &mut self,
        x0: &[f64],
        f0: f64,
        step: &[f64],
        budget: usize,
    ) -> Result<(Vec<f64>, f64), DesignError> {
        let k = x0.len();
        let mut simplex: Vec<(Vec<f64>, f64)> = vec![(x0.to_vec(), f0)];
        for j in 0..k {
            let mut x = x0.to_vec();
            x[j] += if x[j] + step[j] <= self.hi[j] { step[j] } else { -step[j] };
            self.clamp(&mut x);
            let f = self.eval(&x)?;
            simplex.push((x, f));
        }
        let stop = self.evaluations + budget;
        // One iteration costs at most k + 2 evaluations (reflect, contract, shrink k).
        while self.evaluations + k + 2 <= stop {
            simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
            let (best, worst) = (simplex[0].1, simplex[k].1);
            let size = (1..=k)
                .map(|j| (0..k).map(|c| (simplex[j].0[c] - simplex[0].0[c]).abs()).fold(0.0, f64::max))
                .fold(0.0, f64::max);
            if (worst - best).abs() <= 1e-10 * best.abs().max(1e-12) || size < 1e-5 {
                break;
            }
            let centroid: Vec<f64> = (0..k).map(|c| (0..k).map(|j| simplex[j].0[c]).sum::<f64>() / k as f64).collect();
            let along = |s: f64, me: &Self| {
                let mut x: Vec<f64> = (0..k).map(|c| centroid[c] + s * (simplex[k].0[c] - centroid[c])).collect();
                me.clamp(&mut x);
                x
            };
            let xr = along(-1.0, self);
            let fr = self.eval(&xr)?;
            if fr < simplex[0].1 {
                let xe = along(-2.0, self);
                let fe = self.eval(&xe)?;
                simplex[k] = if fe < fr { (xe, fe) } else { (xr, fr) };
            } else if fr < simplex[k - 1].1 {
                simplex[k] = (xr, fr);
            } else {
                let xc = if fr < simplex[k].1 { along(-0.5, self) } else { along(0.5, self) };
                let fc = self.eval(&xc)?;
                if fc < fr.min(simplex[k].1) {
                    simplex[k] = (xc, fc);
                } else {
                    // Shrink towards the best.
                    for j in 1..=k {
                        let mut x: Vec<f64> =
                            (0..k).map(|c| simplex[0].0[c] + 0.5 * (simplex[j].0[c] - simplex[0].0[c])).collect();
                        self.clamp(&mut x);
                        let f = self.eval(&x)?;
                        simplex[j] = (x, f);
                    }
                }
            }
        }
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        Ok(simplex.swap_remove(0))
    }
}

/// Designs gains for `base` (its own gains are ignored; the law is `base.law`): the
/// grid, then Nelder–Mead (§18.1). Deterministic. Never returns gains with ρ ≥ 1.
pub fn design(base: &SampledProblem, o: &DesignOptions) -> Result<Design, DesignError> {
    let t0 = std::time::Instant::now();
    base.validate()?;
    let bad = |what, value: f64, want| Err(DesignError::BadOption { what, value, want });
    if o.grid < 2 || o.grid > 64 {
        return bad("grid", o.grid as f64, "in 2..=64");
    }
    if o.gamma_grid < 1 || o.gamma_grid > 16 {
        return bad("gamma_grid", o.gamma_grid as f64, "in 1..=16");
    }
    for (what, (lo, hi)) in [("alpha_t2", o.alpha_t2), ("beta_t", o.beta_t)] {
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
            return bad(what, lo, "a range 0 < lo < hi");
        }
    }
    if !(o.gamma_max.is_finite() && (0.0..1.0).contains(&o.gamma_max)) {
        return bad("gamma_max", o.gamma_max, "in [0, 1)");
    }
    if o.max_evaluations < 4 || o.max_evaluations > 100_000 {
        return bad("max_evaluations", o.max_evaluations as f64, "in 4..=100000");
    }
    if let Objective::SteadyError { max_radius, helix } = o.objective {
        if !(max_radius.is_finite() && max_radius > 0.0 && max_radius < 1.0) {
            return bad("max_radius", max_radius, "in (0, 1)");
        }
        if !(helix.radius.is_finite() && helix.radius > 0.0 && helix.angular_rate.is_finite()) {
            return bad("helix radius", helix.radius, "finite and > 0");
        }
    }
    let t = base.cycle;
    let with_gamma = base.law == LawForm::Pd && o.gamma_grid > 1 && o.gamma_max > 0.0;
    let mut lo = vec![(o.alpha_t2.0 / (t * t)).ln(), (o.beta_t.0 / t).ln()];
    let mut hi = vec![(o.alpha_t2.1 / (t * t)).ln(), (o.beta_t.1 / t).ln()];
    if with_gamma {
        lo.push(0.0);
        hi.push(o.gamma_max);
    }
    let mut s = Search {
        base,
        objective: o.objective,
        with_gamma,
        lo: lo.clone(),
        hi: hi.clone(),
        evaluations: 0,
        max_evaluations: o.max_evaluations,
        best_radius: (f64::INFINITY, [0.0; 3]),
    };
    let axis = |k: usize, count: usize| -> Vec<f64> {
        (0..count).map(|j| lo[k] + (hi[k] - lo[k]) * j as f64 / (count - 1).max(1) as f64).collect()
    };
    let (ga, gb) = (axis(0, o.grid), axis(1, o.grid));
    let gg = if with_gamma { axis(2, o.gamma_grid) } else { vec![0.0] };
    let mut grid: Vec<(Vec<f64>, f64)> = Vec::new();
    'grid: for &a in &ga {
        for &b in &gb {
            for &g in &gg {
                if s.evaluations >= s.max_evaluations {
                    break 'grid;
                }
                let x = if with_gamma { vec![a, b, g] } else { vec![a, b] };
                let f = s.eval(&x)?;
                grid.push((x, f));
            }
        }
    }
    grid.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut step = vec![(ga[1] - ga[0]) * 0.5, (gb[1] - gb[0]) * 0.5];
    if with_gamma {
        step.push(((hi[2] - lo[2]) / (o.gamma_grid - 1) as f64 * 0.5).max(0.01));
    }
    let mut best = grid[0].clone();
    let starts = o.starts.clamp(1, grid.len());
    for j in 0..starts {
        let left = s.max_evaluations.saturating_sub(s.evaluations);
        let budget = left / (starts - j);
        if budget < 2 * step.len() + 2 {
            break;
        }
        let (x, f) = s.nelder_mead(&grid[j].0.clone(), grid[j].1, &step, budget)?;
        if f < best.1 {
            best = (x, f);
        }
    }
    let g = s.gains(&best.0);
    let p = s.problem(g);
    let verdict = p.verdict()?;
    if !verdict.mean_square_stable {
        let (radius, g) = s.best_radius;
        return Err(DesignError::NotStable { radius, alpha: g[0], beta: g[1], gamma: g[2] });
    }
    let steady = match o.objective {
        Objective::Radius => None,
        Objective::SteadyError { helix, max_radius } => {
            if verdict.radius > max_radius {
                return Err(DesignError::Infeasible { bound: max_radius, radius: s.best_radius.0 });
            }
            Some(steady_error(&p, helix, SAMPLES)?)
        }
    };
    let objective_value = steady.as_ref().map_or(verdict.radius, |e| e.worst);
    Ok(Design {
        alpha: g[0],
        beta: g[1],
        gamma: g[2],
        verdict,
        steady,
        objective_value,
        evaluations: s.evaluations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampled::{Arrivals, BurstChain, SampledLink};

    fn one_link(q: f64, alpha: f64, beta: f64, t: f64) -> SampledProblem {
        SampledProblem {
            followers: 1,
            links: vec![SampledLink { from: 0, to: 1, weight: 1.0 }],
            cycle: t,
            alpha,
            beta,
            gamma: 0.0,
            law: LawForm::Baseline,
            arrivals: Arrivals { pass: vec![q], joint: DMatrix::from_element(1, 1, q), burst: None },
        }
    }

    const HELIX: Helix = Helix { radius: 60.0, angular_rate: 0.006283185307179587 };

    /// One follower, one lossless link, by hand: the z-transform of
    /// (z−1)E = T V + T²/2 U − P, (z−1)V = T U − W, z U = −α E − β V (U_j uses the
    /// samples of E_{j−1}), solved by Cramer's rule at z = e^{iθ}.
    fn closed_form(alpha: f64, beta: f64, t: f64, h: Helix) -> (Complex<f64>, Complex<f64>) {
        let th = h.angular_rate * t;
        let z = Complex::new(th.cos(), th.sin());
        let i = Complex::new(0.0, 1.0);
        let p = -(z - 1.0 - i * th) * h.radius;
        let w = -i * h.angular_rate * (z - 1.0) * h.radius;
        // Unknowns (E, V, U): rows (z−1)E − T V − T²/2 U = p; (z−1)V − T U = w; αE + βV + zU = 0.
        let m = [
            [z - 1.0, Complex::new(-t, 0.0), Complex::new(-0.5 * t * t, 0.0)],
            [Complex::new(0.0, 0.0), z - 1.0, Complex::new(-t, 0.0)],
            [Complex::new(alpha, 0.0), Complex::new(beta, 0.0), z],
        ];
        let det3 = |m: &[[Complex<f64>; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det3(&m);
        let rhs = [p, w, Complex::new(0.0, 0.0)];
        let col = |c: usize| {
            let mut mc = m;
            for (row, v) in mc.iter_mut().zip(rhs) {
                row[c] = v;
            }
            det3(&mc) / d
        };
        (col(0), col(1))
    }

    #[test]
    fn one_follower_steady_error_is_the_closed_form() {
        let t = 20.0;
        for (alpha, beta) in [(1e-4, 0.015), (3.2e-4, 0.035), (5e-5, 0.01)] {
            let p = one_link(1.0, alpha, beta, t);
            let e = steady_error(&p, HELIX, 400).unwrap();
            let (ce, cv) = closed_form(alpha, beta, t, HELIX);
            assert!((e.at_epochs[0] - ce.norm()).abs() < 1e-9 * ce.norm(), "{} vs {}", e.at_epochs[0], ce.norm());
            // The intersample RMS from the closed-form phasors.
            let th = HELIX.angular_rate * t;
            let z = Complex::new(th.cos(), th.sin());
            let i = Complex::new(0.0, 1.0);
            let wv = i * HELIX.angular_rate * (z - 1.0) * HELIX.radius;
            let u = (cv * (z - 1.0) + wv) / t;
            let mut sq = 0.0;
            for k in 0..400 {
                let s = t * k as f64 / 400.0;
                let ws = HELIX.angular_rate * s;
                let x = ce + cv * s + u * (0.5 * s * s) - (Complex::new(ws.cos(), ws.sin()) - 1.0 - i * ws) * 60.0;
                sq += x.norm_sqr();
            }
            let want = (sq / 400.0).sqrt();
            assert!((e.rms[0] - want).abs() < 1e-9 * want, "{} vs {want}", e.rms[0]);
            assert!(e.deterministic);
        }
    }

    #[test]
    fn ge_mean_matches_a_monte_carlo_of_the_discrete_system() {
        // One follower, one link with bursts: the exact first moment (GE mode augmented)
        // against the mean of 20 000 paths of the discrete system in steady state.
        let g = BurstChain { good_to_bad: 0.2, bad_to_good: 0.4, loss_good: 0.1, loss_bad: 0.8 };
        let t = 20.0;
        let mut p = one_link(0.9, 1e-4, 0.015, t);
        p.arrivals.burst = Some(g);
        let want = steady_error(&p, HELIX, 1).unwrap();
        assert!(!want.deterministic);
        let (a0, al) = p.cycle_matrices();
        let th = HELIX.angular_rate * t;
        let (mut rng, paths, cycles) = (Lcg(7), 20_000, 400);
        let a_up = &a0 + &al[0];
        // Mean of e at cycle j over paths, projected onto the phasor at the last cycle.
        let mut mean_x = 0.0;
        let mut mean_y = 0.0;
        for _ in 0..paths {
            let mut zx = DVector::<f64>::zeros(4);
            let mut zy = DVector::<f64>::zeros(4);
            let mut bad = rng.next() < g.good_to_bad / (g.good_to_bad + g.bad_to_good);
            for j in 0..cycles {
                let loss = if bad { g.loss_bad } else { g.loss_good };
                let up = rng.next() < 0.9 && rng.next() >= loss;
                let a = if up { &a_up } else { &a0 };
                let ph = th * j as f64;
                let dp = Complex::new(ph.cos(), ph.sin())
                    * (Complex::new(th.cos(), th.sin()) - 1.0 - Complex::new(0.0, th))
                    * 60.0;
                let dv = Complex::new(ph.cos(), ph.sin())
                    * Complex::new(0.0, HELIX.angular_rate)
                    * (Complex::new(th.cos(), th.sin()) - 1.0)
                    * 60.0;
                zx = a * &zx;
                zy = a * &zy;
                zx[0] -= dp.re;
                zx[1] -= dv.re;
                zy[0] -= dp.im;
                zy[1] -= dv.im;
                let flip = if bad { g.bad_to_good } else { g.good_to_bad };
                if rng.next() < flip {
                    bad = !bad;
                }
            }
            mean_x += zx[0] / paths as f64;
            mean_y += zy[0] / paths as f64;
        }
        let got = (mean_x * mean_x + mean_y * mean_y).sqrt();
        eprintln!("GE mean error: exact {} vs Monte Carlo {got}", want.at_epochs[0]);
        assert!((got - want.at_epochs[0]).abs() < 0.03 * want.at_epochs[0], "{got} vs {}", want.at_epochs[0]);
    }

    /// A small deterministic generator for the Monte Carlo (uniform in [0, 1)).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn the_radius_design_is_a_local_minimum_and_deterministic() {
        let t = 20.0;
        let p = one_link(0.7, 1e-4, 0.015, t);
        let o = DesignOptions { max_evaluations: 300, ..DesignOptions::new(Objective::Radius) };
        let d = design(&p, &o).unwrap();
        eprintln!("{d:?}");
        assert!(d.verdict.mean_square_stable && d.evaluations <= 300, "{d:?}");
        let again = design(&p, &o).unwrap();
        assert_eq!((d.alpha, d.beta, d.verdict.radius), (again.alpha, again.beta, again.verdict.radius));
        // Better than the shipped gains, and no neighbour 2 % away in log space is better.
        assert!(d.verdict.radius < p.verdict().unwrap().radius);
        for (da, db) in [(1.02, 1.0), (0.98, 1.0), (1.0, 1.02), (1.0, 0.98)] {
            let q = SampledProblem { alpha: d.alpha * da, beta: d.beta * db, ..p.clone() };
            let r = q.verdict().unwrap().radius;
            assert!(r >= d.verdict.radius - 1e-6, "({da}, {db}): {r} < {}", d.verdict.radius);
        }
    }

    #[test]
    fn a_channel_that_never_delivers_gets_no_design() {
        // No frame ever arrives: the error is a double integrator, ρ = 1 for every gain.
        let p = one_link(0.0, 1e-4, 0.015, 20.0);
        let o = DesignOptions { max_evaluations: 50, grid: 3, ..DesignOptions::new(Objective::Radius) };
        let e = design(&p, &o).unwrap_err();
        assert!(matches!(e, DesignError::NotStable { .. }), "{e}");
        assert!(!e.to_string().contains('\n'));
    }
}
