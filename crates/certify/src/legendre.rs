//! Bessel–Legendre Lyapunov–Krasovskii functionals of order `N` (docs/certification.md
//! §17; Seuret & Gouaisbaut, "Hierarchy of LMI conditions for the stability analysis of
//! time-delay systems", Systems & Control Letters 81 (2015) 1–7, Theorem 3 and Lemma 3,
//! extended here by the neutral term `C_k Ė(t−τ)` of eq. (28) and by Markov switching).
//!
//! Shifted Legendre polynomials on the window `[t−h, t]`, `u = (s − t + h)/h ∈ [0, 1]`:
//! `ℓ_k(1) = 1`, `ℓ_k(0) = (−1)^k`, `∫_0^1 ℓ_j ℓ_k du = δ_jk / (2k+1)`,
//! `ℓ_k' = Σ_{j<k, k−j odd} 2(2j+1) ℓ_j`. The projections of the state on the window are
//! `Ω_k(t) = ∫_0^1 ℓ_k(u) x(t − h + hu) du`, and by parts (eq. [Υ] of the docs)
//! ```text
//! h Ω̇_k = ∫_{t−h}^t ℓ_k ẋ ds = Υ_k := x(t) − (−1)^k x(t−h) − Σ_{j<k, k−j odd} 2(2j+1) Ω_j.
//! ```
//! Bessel's inequality in `L²(t−h, t)` with weight `R ⪰ 0` gives
//! `h ∫_{t−h}^t ẋᵀRẋ ds ≥ Σ_{k=0}^N (2k+1) Υ_kᵀ R Υ_k` (eq. [BL]); order 0 is Jensen.
//!
//! Two delay classes ([`DelayClass`]):
//! * `Constant`: `τ(t) ≡ h` (the exact constant-delay margin's setting). `ξ = [x(t);
//!   x(t−h); Ω_0 … Ω_{N−1}; v̇(t−h)]`, functional [FL]
//!   `V = χᵀP_kχ + ∫_{t−h}^t xᵀQx + ∫_{t−h}^t v̇ᵀSv̇ + h∫_{−h}^0∫_{t+θ}^t ẋᵀRẋ`,
//!   `χ = [x; Ω_0; …; Ω_{N−1}]`.
//! * `Varying`: `0 ≤ τ(t) ≤ h`, `τ̇ ≤ r` (or unbounded). `ξ = [x(t); x(t−τ); x(t−h);
//!   Ω_0 … Ω_{N−1}; v̇(t−τ)]`, functional [FLV]: the same `χᵀP_kχ` over the fixed window
//!   (so no term depends on `τ̇` except through `1 − τ̇` factors of positive terms), plus
//!   `∫_{t−τ}^t xᵀQ1x + ∫_{t−h}^t xᵀQ2x + ∫_{t−τ}^t v̇ᵀSv̇` and two double integrals, `Ra`
//!   bounded by [BL] on the whole window and `Rb` by Jensen + the reciprocally convex lemma
//!   on `[t−τ, t]`, `[t−h, t−τ]` (docs §4.3). With `Ra = 0`, `P_k = diag(P, 0)` it is the
//!   reciprocally convex form [Φ] of §4.3, so it never certifies less in exact arithmetic.
//!
//! As in [`crate::functional`], the LMIs are kept twice: as [`Term`]s for the SDP and as
//! the direct matrix formula [`LegendreLayout::phi`] for the independent check.

use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::check::{eig_range, eig_rounding, CheckReport};
use crate::functional::{block_matrices, vel_sel, Block, Lmi, Shape, Term, VarId};
use crate::problem::{CertifyProblem, DelayRate, KktSolver, Options, Variant, MAX_FULL_FOLLOWERS};
use crate::sdp::{self, SolverStatus};
use crate::sweep::MaxDelay;
use crate::system::ErrorSystem;
use crate::{spectral_radius, variant_system, verdict, CertifyError, Reason, RunVerdict};

/// The highest Legendre order accepted (the LMI grows like `(N+3)·2N_f`; order 8 on the
/// paper set is 84 rows, and the hierarchy has converged long before, docs §17).
pub const MAX_ORDER: usize = 8;

/// The order `lmi-tool --constant-delay` uses without `--order` (measured, docs §17.3:
/// order 1 certifies 1.6 s on the TDMA union where order 0 refuses 1.5 s; order 2 costs
/// ≈ 4× more per solve and was not seen certifying more at the boundary).
pub const DEFAULT_ORDER: usize = 1;

/// What the delay is assumed to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DelayClass {
    /// `τ(t) ≡ h_d`: one constant delay (what `certify::margin` computes exactly).
    Constant,
    /// `0 ≤ τ(t) ≤ h_d` with the problem's rate bound (`τ̇ ≤ r`, or unbounded).
    Varying,
}

/// The Bessel–Legendre certificate's settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LegendreSpec {
    /// Legendre order `N ≥ 0` (0 = Jensen on the whole window).
    pub order: usize,
    pub class: DelayClass,
}

/// Outcome of one Bessel–Legendre certification.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LegendreCertificate {
    pub verdict: RunVerdict,
    pub spec: LegendreSpec,
    pub variant: Variant,
    pub h_d: f64,
    pub r: DelayRate,
    /// Optimal `t` of the margin SDP (`Σ tr = 1`).
    pub margin: f64,
    pub status: SolverStatus,
    pub iterations: u32,
    pub solve_time: f64,
    pub wall_time: f64,
    pub check: Option<CheckReport>,
    /// (scalar unknowns, LMI dimension of one `Φ_k`).
    pub size: (usize, usize),
}

impl LegendreCertificate {
    pub fn is_certified(&self) -> bool {
        self.verdict.is_certified()
    }
}

/// Blocks of `ξ` (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LegendreXi {
    pub n: usize,
    pub order: usize,
    pub varying: bool,
    pub neutral: bool,
}

impl LegendreXi {
    fn sizes(&self) -> Vec<usize> {
        let mut v = vec![self.n; 2 + usize::from(self.varying) + self.order];
        if self.neutral {
            v.push(self.n / 2);
        }
        v
    }
    pub fn dim(&self) -> usize {
        self.sizes().iter().sum()
    }
    /// Index of `x(t−h)`.
    fn ih(&self) -> usize {
        1 + usize::from(self.varying)
    }
    /// Index of the delayed state the system reads: `x(t−τ)` (= `x(t−h)` for a constant delay).
    fn itau(&self) -> usize {
        1
    }
    fn iom(&self, j: usize) -> usize {
        self.ih() + 1 + j
    }
    fn iw(&self) -> Option<usize> {
        self.neutral.then_some(self.ih() + 1 + self.order)
    }
    fn offset(&self, i: usize) -> usize {
        self.sizes()[..i].iter().sum()
    }
    /// Block selector `e_i`.
    fn sel(&self, i: usize) -> DMatrix<f64> {
        let (sizes, off) = (self.sizes(), self.offset(i));
        DMatrix::from_fn(sizes[i], self.dim(), |a, b| if b == off + a { 1.0 } else { 0.0 })
    }
}

/// `Υ_k` as a selector (`n × dim`): `e_0 − (−1)^k e_h − Σ_{j<k, k−j odd} 2(2j+1) e_Ω_j`.
fn upsilon(xi: &LegendreXi, k: usize) -> DMatrix<f64> {
    let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
    let mut u = xi.sel(0) - xi.sel(xi.ih()) * sign;
    for j in (0..k).filter(|j| (k - j) % 2 == 1) {
        u -= xi.sel(xi.iom(j)) * (2.0 * (2 * j + 1) as f64);
    }
    u
}

/// The variables, constraints and data of one Bessel–Legendre problem.
#[derive(Clone, Debug)]
pub struct LegendreLayout {
    pub xi: LegendreXi,
    pub blocks: Vec<Block>,
    pub lmis: Vec<Lmi>,
    pub t_index: usize,
    /// `P_k` per LMI mode, and the modes: `(system mode, P block, Markov weights)`.
    pub modes: Vec<(usize, VarId, Vec<(VarId, f64)>)>,
    pub p: Vec<VarId>,
    pub q1: Option<VarId>,
    pub q2: VarId,
    pub s: Option<VarId>,
    pub ra: VarId,
    pub rb: Option<VarId>,
    pub x: Option<VarId>,
    h: f64,
    /// `1 − r` of the `Q1` term and `1 − r_n` of the `S` term.
    q1_factor: f64,
    s_factor: f64,
}

/// Everything fixed about one problem: the system, `h`, and the factors of the rate.
struct Data<'a> {
    sys: &'a ErrorSystem,
    rates: &'a DMatrix<f64>,
    variant: Variant,
    h: f64,
    spec: LegendreSpec,
    rate: DelayRate,
    neutral_constant: bool,
}

impl Data<'_> {
    /// `Γ_k`: `ẋ(t) = Γ_k ξ`.
    fn gamma(&self, xi: &LegendreXi, k: usize) -> DMatrix<f64> {
        let (b, c) = &self.sys.modes[k];
        let mut g = &self.sys.a * xi.sel(0) + b * xi.sel(xi.itau());
        if let Some(iw) = xi.iw() {
            g += c * vel_sel(xi.n).transpose() * xi.sel(iw);
        }
        g
    }

    /// `G` (`χ = Gξ`) and `H` (`χ̇ = Hξ`) in mode `k`.
    fn g_h(&self, xi: &LegendreXi, k: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, dim, nn) = (xi.n, xi.dim(), xi.order + 1);
        let mut g = DMatrix::zeros(nn * n, dim);
        let mut hm = DMatrix::zeros(nn * n, dim);
        g.view_mut((0, 0), (n, dim)).copy_from(&xi.sel(0));
        hm.view_mut((0, 0), (n, dim)).copy_from(&self.gamma(xi, k));
        for j in 0..xi.order {
            g.view_mut(((j + 1) * n, 0), (n, dim)).copy_from(&xi.sel(xi.iom(j)));
            hm.view_mut(((j + 1) * n, 0), (n, dim)).copy_from(&(upsilon(xi, j) / self.h));
        }
        (g, hm)
    }

    fn layout(&self, with_terms: bool) -> LegendreLayout {
        let n = self.sys.dim();
        let varying = self.spec.class == DelayClass::Varying;
        let bounded = matches!(self.rate, DelayRate::Bounded(_));
        let neutral = self.sys.is_neutral();
        let xi = LegendreXi { n, order: self.spec.order, varying, neutral };
        let nn = (xi.order + 1) * n;
        let mut blocks: Vec<Block> = Vec::new();
        let mut add = |name: String, shape: Shape, in_trace: bool| {
            let offset = blocks.last().map_or(0, |b: &Block| b.offset + b.shape.scalars());
            blocks.push(Block { name, shape, offset, in_trace });
            blocks.len() - 1
        };
        let lmi_modes: Vec<usize> = match self.variant {
            Variant::Markov | Variant::Common => (0..self.sys.modes.len()).collect(),
            Variant::FixedUnion | Variant::FixedMode(_) => vec![0],
        };
        let p: Vec<VarId> = match self.variant {
            Variant::Markov => (0..lmi_modes.len()).map(|k| add(format!("P{}", k + 1), Shape::Sym(nn), true)).collect(),
            _ => vec![add("P".into(), Shape::Sym(nn), true)],
        };
        // A constant delay has no τ(t): its Q1 and S parts live on [t−h, t] (factor 1).
        let q1 = (varying && bounded).then(|| add("Q1".into(), Shape::Sym(n), true));
        let q2 = add("Q2".into(), Shape::Sym(n), true);
        let (q1_factor, s_factor) = match (varying, self.rate) {
            (false, _) => (1.0, 1.0),
            (true, DelayRate::Bounded(r)) => (1.0 - r, if self.neutral_constant { 1.0 } else { 1.0 - r }),
            (true, DelayRate::Unbounded) => (0.0, if self.neutral_constant { 1.0 } else { 0.0 }),
        };
        let s = (neutral && s_factor > 0.0).then(|| add("S".into(), Shape::Sym(n / 2), true));
        let ra = add("Ra".into(), Shape::Sym(n), true);
        let rb = varying.then(|| add("Rb".into(), Shape::Sym(n), true));
        let xv = varying.then(|| add("X".into(), Shape::Full(n), false));
        let t_index = blocks.last().map_or(0, |b| b.offset + b.shape.scalars());
        let mut modes = Vec::new();
        let mut lmis = Vec::new();
        let e = |i: usize| xi.sel(i);
        let h2 = self.h * self.h;
        for (idx, &k) in lmi_modes.iter().enumerate() {
            let pk = if self.variant == Variant::Markov { p[idx] } else { p[0] };
            let markov: Vec<(VarId, f64)> = if self.variant == Variant::Markov {
                (0..lmi_modes.len())
                    .filter(|&j| self.rates[(k, j)] != 0.0)
                    .map(|j| (p[j], self.rates[(k, j)]))
                    .collect()
            } else {
                vec![]
            };
            modes.push((k, pk, markov.clone()));
            if !with_terms {
                continue;
            }
            // F = −Φ_k as Σ c·He(Lᵀ X M); a quadratic form +LᵀXL in Φ is c = −½.
            let quad =
                |var: VarId, l: &DMatrix<f64>, coef: f64| Term { var, l: l.clone(), m: l.clone(), c: -0.5 * coef };
            let (g, hm) = self.g_h(&xi, k);
            let gam = self.gamma(&xi, k);
            let mut t = vec![Term { var: pk, l: g.clone(), m: hm, c: -1.0 }];
            for &(pj, lam) in &markov {
                t.push(quad(pj, &g, lam));
            }
            if let Some(q1) = q1 {
                t.push(quad(q1, &e(0), 1.0));
                t.push(quad(q1, &e(xi.itau()), -q1_factor));
            }
            t.push(quad(q2, &e(0), 1.0));
            t.push(quad(q2, &e(xi.ih()), -1.0));
            if let (Some(s), Some(iw)) = (s, xi.iw()) {
                t.push(quad(s, &(vel_sel(n) * &gam), 1.0));
                t.push(quad(s, &e(iw), -s_factor));
            }
            t.push(quad(ra, &gam, h2));
            for kk in 0..=xi.order {
                t.push(quad(ra, &upsilon(&xi, kk), -((2 * kk + 1) as f64)));
            }
            if let (Some(rb), Some(xv)) = (rb, xv) {
                let d1 = e(0) - e(xi.itau());
                let d2 = e(xi.itau()) - e(xi.ih());
                t.push(quad(rb, &gam, h2));
                t.push(quad(rb, &d1, -1.0));
                t.push(quad(rb, &d2, -1.0));
                t.push(Term { var: xv, l: d1, m: d2, c: 1.0 });
            }
            lmis.push(Lmi { name: format!("Phi{}", k + 1), dim: xi.dim(), terms: t, mode: Some(idx) });
        }
        if with_terms {
            let eye = |m: usize| DMatrix::<f64>::identity(m, m);
            let psd: Vec<VarId> = p.iter().copied().chain(q1).chain([q2]).chain(s).chain([ra]).collect();
            for v in psd {
                let ev = eye(blocks[v].shape.n());
                lmis.push(Lmi {
                    name: blocks[v].name.clone(),
                    dim: ev.nrows(),
                    terms: vec![Term { var: v, l: ev.clone(), m: ev, c: 0.5 }],
                    mode: None,
                });
            }
            if let (Some(rb), Some(xv)) = (rb, xv) {
                let top = DMatrix::from_fn(n, 2 * n, |a, b| if b == a { 1.0 } else { 0.0 });
                let bot = DMatrix::from_fn(n, 2 * n, |a, b| if b == n + a { 1.0 } else { 0.0 });
                lmis.push(Lmi {
                    name: "[Rb X; X' Rb]".into(),
                    dim: 2 * n,
                    terms: vec![
                        Term { var: rb, l: top.clone(), m: top.clone(), c: 0.5 },
                        Term { var: rb, l: bot.clone(), m: bot.clone(), c: 0.5 },
                        Term { var: xv, l: top, m: bot, c: 1.0 },
                    ],
                    mode: None,
                });
            }
        }
        LegendreLayout { xi, blocks, lmis, t_index, modes, p, q1, q2, s, ra, rb, x: xv, h: self.h, q1_factor, s_factor }
    }
}

/// Decoded decision matrices (one per block of the layout) and `t`.
#[derive(Clone, Debug)]
pub struct LegendreDecision {
    pub mats: Vec<DMatrix<f64>>,
    pub t: f64,
}

fn decode(layout: &LegendreLayout, x: &[f64]) -> LegendreDecision {
    LegendreDecision { mats: block_matrices(&layout.blocks, x), t: x[layout.t_index] }
}

impl LegendreLayout {
    /// `Φ_k` (docs §17, eq. [ΦL]/[ΦLV]) by direct block algebra from the decoded
    /// matrices, independent of the SDP terms:
    /// ```text
    /// Φ_k = He(Gᵀ P_k H_k) + Gᵀ(Σ_j λ_kj P_j)G + e0ᵀ(Q1 + Q2)e0 − (1−r) eτᵀQ1eτ − ehᵀQ2eh
    ///     + Γ_kᵀ(JᵀSJ + h²(Ra + Rb))Γ_k − (1−r_n) ewᵀSew − Σ_{k'=0}^N (2k'+1) Υ_k'ᵀ Ra Υ_k'
    ///     − Ψᵀ[Rb X; Xᵀ Rb]Ψ,   Ψ = [e0 − eτ; eτ − eh].
    /// ```
    fn phi(&self, d: &Data, dec: &LegendreDecision, lmi_mode: usize) -> DMatrix<f64> {
        let xi = &self.xi;
        let n = xi.n;
        let (k, pk, markov) = &self.modes[lmi_mode];
        let m = |v: VarId| &dec.mats[v];
        let (g, hm) = d.g_h(xi, *k);
        let gam = d.gamma(xi, *k);
        let gp = g.transpose() * m(*pk) * &hm;
        let mut phi = &gp + gp.transpose();
        for &(pj, lam) in markov {
            phi += g.transpose() * m(pj) * &g * lam;
        }
        let (e0, eh, et) = (xi.sel(0), xi.sel(xi.ih()), xi.sel(xi.itau()));
        let quad = |l: &DMatrix<f64>, x: &DMatrix<f64>| l.transpose() * x * l;
        if let Some(q1) = self.q1 {
            phi += quad(&e0, m(q1)) - quad(&et, m(q1)) * self.q1_factor;
        }
        phi += quad(&e0, m(self.q2)) - quad(&eh, m(self.q2));
        let mut weight = m(self.ra) * (self.h * self.h);
        if let Some(rb) = self.rb {
            weight += m(rb) * (self.h * self.h);
        }
        if let (Some(s), Some(iw)) = (self.s, xi.iw()) {
            let jv = vel_sel(n);
            weight += jv.transpose() * m(s) * &jv;
            phi -= quad(&xi.sel(iw), m(s)) * self.s_factor;
        }
        phi += quad(&gam, &weight);
        for kk in 0..=xi.order {
            phi -= quad(&upsilon(xi, kk), m(self.ra)) * ((2 * kk + 1) as f64);
        }
        if let (Some(rb), Some(x)) = (self.rb, self.x) {
            let (d1, d2) = (&e0 - &et, &et - &eh);
            phi -= quad(&d1, m(rb)) + quad(&d2, m(rb));
            let c = d1.transpose() * m(x) * &d2;
            phi -= &c + c.transpose();
        }
        phi
    }

    /// The matrices that must be positive definite, by name.
    fn positive_blocks(&self, dec: &LegendreDecision) -> Vec<(String, DMatrix<f64>)> {
        let mut out: Vec<(String, DMatrix<f64>)> = Vec::new();
        for v in self.p.iter().copied().chain(self.q1).chain([self.q2]).chain(self.s).chain([self.ra]) {
            out.push((self.blocks[v].name.clone(), dec.mats[v].clone()));
        }
        if let (Some(rb), Some(x)) = (self.rb, self.x) {
            let n = self.xi.n;
            let mut rx = DMatrix::zeros(2 * n, 2 * n);
            rx.view_mut((0, 0), (n, n)).copy_from(&dec.mats[rb]);
            rx.view_mut((n, n), (n, n)).copy_from(&dec.mats[rb]);
            rx.view_mut((0, n), (n, n)).copy_from(&dec.mats[x]);
            rx.view_mut((n, 0), (n, n)).copy_from(&dec.mats[x].transpose());
            out.push(("[Rb X; X' Rb]".into(), rx));
        }
        out
    }
}

/// Rounding bound of forming `Φ_k` (as in [`crate::check`]): every entry is a sum of
/// products over at most `m = 4·dim + 32·(N+2)` operations, so its error is at most
/// `γ_m` times the same sum over absolute values, bounded by `s_F·Σ_terms 2|c|‖L‖_F‖M‖_F`
/// (`s_F` the largest Frobenius norm of a decision block); doubled for the rounding of the data.
fn phi_rounding(layout: &LegendreLayout, terms: &[Term], dec: &LegendreDecision) -> f64 {
    let coef: f64 = terms.iter().map(|t| 2.0 * t.c.abs() * t.l.norm() * t.m.norm()).sum();
    let s_f = dec.mats.iter().map(|m| m.norm()).fold(0.0, f64::max);
    let ops = 4.0 * layout.xi.dim() as f64 + 32.0 * (layout.xi.order as f64 + 2.0);
    let gamma_m = ops * f64::EPSILON / (1.0 - ops * f64::EPSILON);
    2.0 * gamma_m * s_f * coef
}

/// The independent check (docs §7 applied to §17): `λ_max(Φ_k) ≤ −lmi_tol·s_Φ` for every
/// mode, `λ_min ≥ pos_tol·s` for every positive block, each threshold at least the
/// rounding bounds.
fn check(d: &Data, layout: &LegendreLayout, dec: &LegendreDecision, o: &Options) -> CheckReport {
    let full = d.layout(true); // the terms, only for the rounding bound's data norms
    let pos = layout.positive_blocks(dec);
    let spectral = |m: &DMatrix<f64>| {
        let (lo, hi) = eig_range(m);
        lo.abs().max(hi.abs())
    };
    let mut scale: f64 = 0.0;
    for (i, m) in dec.mats.iter().enumerate() {
        scale = scale.max(if Some(i) == layout.x { m.norm() } else { spectral(m) });
    }
    let finite = dec.mats.iter().all(|m| m.iter().all(|v| v.is_finite()));
    let mut failure = (!finite || scale == 0.0).then(|| "decision matrices are zero or not finite".to_string());
    let phis: Vec<DMatrix<f64>> = (0..layout.modes.len()).map(|k| layout.phi(d, dec, k)).collect();
    let phi_scale = phis.iter().map(spectral).fold(scale, f64::max);
    let rounding = phis
        .iter()
        .zip(&full.lmis)
        .map(|(phi, lmi)| phi_rounding(layout, &lmi.terms, dec) + eig_rounding(phi))
        .fold(0.0, f64::max);
    let lmi_threshold = -(o.lmi_tol * phi_scale).max(rounding);
    let pos_rounding = pos.iter().map(|(_, m)| eig_rounding(m)).fold(0.0, f64::max);
    let pos_threshold = (o.pos_tol * scale).max(pos_rounding);
    let mut max_eig_phi = f64::NEG_INFINITY;
    for (k, phi) in phis.iter().enumerate() {
        let (_, hi) = eig_range(phi);
        max_eig_phi = max_eig_phi.max(hi);
        if !(hi <= lmi_threshold) && failure.is_none() {
            failure = Some(format!("λ_max(Phi{}) = {hi:.3e} > {lmi_threshold:.3e}", layout.modes[k].0 + 1));
        }
    }
    let (mut min_eig_p, mut min_eig_psd) = (f64::INFINITY, f64::INFINITY);
    for (i, (name, m)) in pos.iter().enumerate() {
        let (lo, _) = eig_range(m);
        if i < layout.p.len() {
            min_eig_p = min_eig_p.min(lo);
        } else {
            min_eig_psd = min_eig_psd.min(lo);
        }
        if !(lo >= pos_threshold) && failure.is_none() {
            failure = Some(format!("λ_min({name}) = {lo:.3e} < {pos_threshold:.3e}"));
        }
    }
    CheckReport {
        max_eig_phi,
        min_eig_p,
        min_eig_psd,
        scale,
        c_norm_s: None,
        lmi_threshold,
        pos_threshold,
        passed: failure.is_none(),
        failure,
    }
}

/// Certifies `problem` with the order-`spec.order` Bessel–Legendre functional (full LMI,
/// up to [`MAX_FULL_FOLLOWERS`] followers; `opts.variant`, tolerances and solver settings
/// as for [`crate::certify`]; `opts.form`, `method`, `symmetry` are not used). For
/// `DelayClass::Constant` the rate bound of the problem is not used: the claim is
/// stability for the one constant delay `τ ≡ h_d`.
pub fn certify(
    problem: &CertifyProblem,
    opts: &Options,
    spec: LegendreSpec,
) -> Result<LegendreCertificate, CertifyError> {
    problem.validate()?;
    if spec.order > MAX_ORDER {
        return Err(CertifyError::BadSearch(format!(
            "Legendre order {} is above {MAX_ORDER}: use --order 0 … {MAX_ORDER}",
            spec.order
        )));
    }
    let n = problem.followers();
    if n > MAX_FULL_FOLLOWERS {
        return Err(CertifyError::FullTooLarge { followers: n, max: MAX_FULL_FOLLOWERS });
    }
    // Long delays are solved in their own time unit (docs §15; exact).
    let solved;
    let p = match crate::time_unit(problem.h_d) {
        Some(s) => {
            solved = crate::in_time_unit(problem, s);
            &solved
        }
        None => problem,
    };
    let t0 = Instant::now();
    let sys = variant_system(p, opts)?;
    let d = Data {
        sys: &sys,
        rates: &p.rates,
        variant: opts.variant,
        h: p.h_d,
        spec,
        rate: p.r,
        neutral_constant: opts.neutral_constant_delay,
    };
    let layout = d.layout(true);
    let size = (layout.t_index + 1, layout.xi.dim());
    let refuse = |why: Reason| LegendreCertificate {
        verdict: why.into(),
        spec,
        variant: opts.variant,
        h_d: problem.h_d,
        r: problem.r,
        margin: f64::NAN,
        status: SolverStatus::NotRun,
        iterations: 0,
        solve_time: 0.0,
        wall_time: t0.elapsed().as_secs_f64(),
        check: None,
        size,
    };
    let radius = sys.modes.iter().map(|(_, c)| spectral_radius(c)).fold(0.0, f64::max);
    // The same refusals as the other functional's (one wording, `verdict::Reason`).
    if let Some(why) = verdict::before_solve(radius, sys.is_neutral(), layout.s.is_some()) {
        return Ok(refuse(why));
    }
    let data = sdp::assemble_parts(&layout.blocks, &layout.lmis, layout.t_index);
    let mut res = sdp::solve(&data, opts)?;
    let other_kkt = match opts.kkt {
        KktSolver::Faer => KktSolver::Qdldl,
        KktSolver::Qdldl => KktSolver::Faer,
    };
    // The retries of `solve_system` (docs §7): a hiccup must not end a search early.
    for retry in [
        Options { tol: 10.0 * opts.tol, ..*opts },
        Options { kkt: other_kkt, ..*opts },
        Options { lean_solver: false, ..*opts },
        Options { chordal: !opts.chordal, lean_solver: false, ..*opts },
    ] {
        if !matches!(
            res.status,
            SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress | SolverStatus::NumericalError
        ) {
            break;
        }
        let before = res.solve_time;
        res = sdp::solve(&data, &retry)?;
        res.solve_time += before;
    }
    let dec = decode(&layout, &res.x);
    let check_layout = d.layout(false);
    let report = check(&d, &check_layout, &dec, opts);
    let verdict = verdict::of_solve(res.status, dec.t, &report);
    Ok(LegendreCertificate {
        verdict,
        spec,
        variant: opts.variant,
        h_d: problem.h_d,
        r: problem.r,
        margin: dec.t,
        status: res.status,
        iterations: res.iterations,
        solve_time: res.solve_time,
        wall_time: t0.elapsed().as_secs_f64(),
        check: Some(report),
        size,
    })
}

/// Largest certified `h_d` to `resolution` s with the Bessel–Legendre functional: doubling
/// from the problem's `h_d` (clamped into `[resolution, h_max]`) to a failing point, or
/// halving to a certified one, then bisection of the bracket. Like every search of
/// [`crate::sweep`] it assumes the certified delays form an interval; every returned
/// bound is a certified point and `first_failure` a failing one within `resolution`.
pub fn max_delay(
    p: &CertifyProblem,
    o: &Options,
    spec: LegendreSpec,
    resolution: f64,
    h_max: f64,
) -> Result<MaxDelay, CertifyError> {
    if !(resolution >= crate::sweep::MIN_DELAY_RESOLUTION
        && h_max > resolution
        && h_max <= crate::sweep::MAX_DELAY_SEARCHED)
    {
        return Err(CertifyError::BadSearch(format!(
            "need {} ≤ resolution ({resolution}) < h_max ({h_max}) ≤ {}",
            crate::sweep::MIN_DELAY_RESOLUTION,
            crate::sweep::MAX_DELAY_SEARCHED
        )));
    }
    let mut solves = 0;
    let mut ok = |h: f64| -> Result<bool, CertifyError> {
        solves += 1;
        let q = CertifyProblem { h_d: h, ..p.clone() };
        let c = certify(&q, o, spec)?;
        if o.trace {
            eprintln!("TRACE legendre {spec:?} h {h} ok {} t {:e} {:.3}s", c.is_certified(), c.margin, c.wall_time);
        }
        Ok(c.is_certified())
    };
    let mut h = p.h_d.clamp(resolution, h_max);
    let (mut lo, mut hi);
    if ok(h)? {
        lo = h;
        loop {
            if lo >= h_max {
                return Ok(MaxDelay { h_d: Some(lo), first_failure: None, solves });
            }
            h = (lo * 2.0).min(h_max);
            if ok(h)? {
                lo = h;
            } else {
                hi = h;
                break;
            }
        }
    } else {
        hi = h;
        loop {
            h = hi / 2.0;
            if ok(h)? {
                lo = h;
                break;
            }
            hi = h;
            if hi <= resolution {
                return Ok(MaxDelay { h_d: None, first_failure: Some(hi), solves });
            }
        }
    }
    while hi - lo > resolution {
        let mid = 0.5 * (lo + hi);
        if ok(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(MaxDelay { h_d: Some(lo), first_failure: Some(hi), solves })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ℓ_k(u)` by the explicit formula `ℓ_k(u) = Σ_l (−1)^(k+l) C(k,l) C(k+l,l) u^l`, a
    /// second definition (the code uses only the endpoint values and `ℓ_k'`).
    fn legendre(k: usize, u: f64) -> f64 {
        let c = |a: usize, b: usize| (0..b).fold(1.0, |acc, i| acc * (a - i) as f64 / (i + 1) as f64);
        (0..=k).map(|l| (-1f64).powi((k + l) as i32) * c(k, l) * c(k + l, l) * u.powi(l as i32)).sum()
    }

    /// Simpson's rule on [0, 1].
    fn integrate(f: impl Fn(f64) -> f64) -> f64 {
        let m = 2000;
        let h = 1.0 / m as f64;
        (0..=m)
            .map(|i| {
                f(i as f64 * h)
                    * if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    }
            })
            .sum::<f64>()
            * h
            / 3.0
    }

    #[test]
    fn legendre_polynomials_are_orthogonal_with_the_endpoint_values_used() {
        for j in 0..5 {
            assert!((legendre(j, 1.0) - 1.0).abs() < 1e-12);
            assert!((legendre(j, 0.0) - (-1f64).powi(j as i32)).abs() < 1e-12);
            for k in 0..5 {
                let ip = integrate(|u| legendre(j, u) * legendre(k, u));
                let want = if j == k { 1.0 / (2 * k + 1) as f64 } else { 0.0 };
                assert!((ip - want).abs() < 1e-9, "⟨ℓ{j}, ℓ{k}⟩ = {ip}");
            }
        }
    }

    /// `h Ω̇_k = Υ_k` (eq. [Υ]) against a finite difference of `Ω_k(t)` for a scalar
    /// trajectory `x(s) = sin(1.3 s) + 0.4 s²`, with `Υ_k` from [`upsilon`]'s coefficients.
    #[test]
    fn upsilon_is_the_derivative_of_the_projections() {
        let x = |s: f64| (1.3 * s).sin() + 0.4 * s * s;
        let h = 0.9;
        let t = 0.7;
        let omega = |k: usize, t: f64| integrate(|u| legendre(k, u) * x(t - h + h * u));
        let order = 4;
        let xi = LegendreXi { n: 1, order, varying: false, neutral: false };
        // ξ = [x(t); x(t−h); Ω_0 … Ω_{N−1}] (n = 1).
        let mut v = vec![x(t), x(t - h)];
        v.extend((0..order).map(|j| omega(j, t)));
        let v = DMatrix::from_column_slice(v.len(), 1, &v);
        for k in 0..=order {
            let dt = 1e-4;
            let fd = (omega(k, t + dt) - omega(k, t - dt)) / (2.0 * dt);
            let ups = (upsilon(&xi, k) * &v)[(0, 0)];
            assert!((h * fd - ups).abs() < 1e-6, "k {k}: h·Ω̇ = {} vs Υ = {ups}", h * fd);
        }
    }

    /// Bessel–Legendre [BL] on a trajectory: `h ∫ ẋ² ≥ Σ_{k≤N} (2k+1) Υ_k²`, increasing
    /// in `N` and tending to the integral.
    #[test]
    fn bessel_legendre_bound_is_below_the_integral_and_increases() {
        let xd = |s: f64| 1.3 * (1.3 * s).cos() + 0.8 * s + (5.0 * s).sin();
        let x = |s: f64| (1.3 * s).sin() + 0.4 * s * s - (5.0 * s).cos() / 5.0;
        let (h, t) = (1.1, 0.3);
        let lhs = h * h * integrate(|u| xd(t - h + h * u).powi(2));
        let order = 6;
        let xi = LegendreXi { n: 1, order: order + 1, varying: false, neutral: false };
        let mut v = vec![x(t), x(t - h)];
        v.extend((0..=order).map(|j| integrate(|u| legendre(j, u) * x(t - h + h * u))));
        let v = DMatrix::from_column_slice(v.len(), 1, &v);
        let mut prev = 0.0;
        let mut bound = 0.0;
        for k in 0..=order {
            bound += (2 * k + 1) as f64 * (upsilon(&xi, k) * &v)[(0, 0)].powi(2);
            assert!(bound <= lhs * (1.0 + 1e-9) && bound >= prev, "N {k}: {bound} vs {lhs}");
            prev = bound;
        }
        assert!(bound > 0.999 * lhs, "order {order}: {bound} vs {lhs}");
    }

    #[test]
    fn the_direct_formula_equals_the_sdp_terms() {
        // Φ from the terms Σ c·He(LᵀXM) (what the SDP assembles, negated) equals
        // LegendreLayout::phi for random decision matrices, in both classes and variants.
        let p = crate::problem::sets::paper_problem(crate::problem::sets::tdma());
        for (variant, class, order) in [
            (Variant::FixedUnion, DelayClass::Constant, 2),
            (Variant::Markov, DelayClass::Varying, 1),
            (Variant::FixedUnion, DelayClass::Varying, 3),
        ] {
            let o = Options { variant, ..Options::default() };
            let sys = variant_system(&p, &o).unwrap();
            let spec = LegendreSpec { order, class };
            let d = Data { sys: &sys, rates: &p.rates, variant, h: 0.9, spec, rate: p.r, neutral_constant: false };
            let layout = d.layout(true);
            let mut seed = 7u64;
            let mut rnd = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            };
            let x: Vec<f64> = (0..=layout.t_index).map(|_| rnd()).collect();
            let dec = decode(&layout, &x);
            for lmi in layout.lmis.iter().filter(|l| l.mode.is_some()) {
                let mut f = DMatrix::zeros(lmi.dim, lmi.dim);
                for t in &lmi.terms {
                    let c = t.l.transpose() * &dec.mats[t.var] * &t.m * t.c;
                    f += &c + c.transpose();
                }
                let phi = layout.phi(&d, &dec, lmi.mode.unwrap());
                let err = (&phi + &f).amax();
                assert!(err < 1e-12 * phi.amax().max(1.0), "{variant:?} {class:?}: {err}");
            }
        }
    }
}
