//! The exact mean-square verdict of the sampled (modem) channel (docs/certification.md
//! §18). Plain matrices and numbers only: `certify::scenario` maps a modem scenario
//! onto [`SampledProblem`] and [`MacGeometry`].
//!
//! **The per-cycle closed loop** [S1]. Under the epoch rule (`formation::channel`,
//! `DelayModel::Epoch`) every control step of cycle j (t ∈ [E_j, E_{j+1}), E_j = j·T_c)
//! uses the packets of step E_{j−1} — the follower's own and its neighbours' — over
//! the links whose epoch-(j−1) frame arrived. The command is therefore one constant U_j
//! for the whole cycle. Per output axis and follower i, with e, ė the error against the
//! offset slot and a leader at constant velocity (the unforced error system, §1), and
//! η̈ = U (feedback linearization exact: nothing saturates, §18):
//!
//! ```text
//! U_{i,j} = −Σ_l δ_{l,j} w_l [α (e_i − e_s) + β (ė_i − ė_s)](E_{j−1})
//!           − γ Σ_{l, s ≠ 0} δ_{l,j} w_l (U_{i,j−1} − U_{s,j−1})        (PD law only)
//! e_i(E_{j+1}) = e_i + T_c ė_i + T_c²/2 U_{i,j},   ė_i(E_{j+1}) = ė_i + T_c U_{i,j}
//! ```
//!
//! (l = s → i over the links into i, e_0 = 0; the γ term uses the packets' η̈, which is
//! the command held over the cycle before.) With z_j = (e, ė at E_j; e, ė at E_{j−1};
//! U_{j−1}) per follower, z_{j+1} = A(δ_j) z_j with A **affine in the link
//! indicators**: A(δ) = A₀ + Σ_l δ_l A_l [S2].
//!
//! **The second moment** [S3]. E[A ⊗ A] then needs only the first and second moments of
//! δ: E[A ⊗ A] = Ā ⊗ Ā + Σ_{l,m} Cov(δ_l, δ_m) A_l ⊗ A_m, Ā = A₀ + Σ E[δ_l] A_l. The
//! frame fates split into a part drawn afresh every cycle (ALOHA send times, SNR errors;
//! at the slot geometry; i.i.d. over cycles, correlated over links) and the per-link
//! Gilbert–Elliott chains (Markov, independent over links). With the GE states g as the
//! Markov mode, the Costa–Fragoso–Marques operator
//! X'(g') = Σ_g p(g, g') E[A X Aᵀ | g] is exact, and the system is mean-square stable iff
//! its spectral radius is < 1.
//!
//! **Size** [S4]. Every A(δ) is block lower triangular over the strongly connected blocks
//! of the union graph (senders first), so the operator is block triangular over the pairs
//! of blocks (a, b) and its spectrum is the union of the pair operators'
//! X_ab ↦ E[A_aa X_ab A_bbᵀ]. Only the links into a and b enter a pair, and the other
//! links' independent GE chains lump out exactly (the operator is the pair's ⊗ their
//! stochastic matrix, whose spectral radius is 1). The five axes share δ but are
//! identical and uncoupled: their cross moments obey the same operator, so one axis is
//! exact.

use nalgebra::{DMatrix, DVector};

use crate::cascade;
use crate::TopologyMode;

/// Which follower law the cycle's command comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawForm {
    /// Eq. (27): position, velocity and (γ) the neighbours' held accelerations.
    Pd,
    /// Ref. [13]: eq. (27) without the γ term.
    Baseline,
}

impl LawForm {
    /// The law's name, as serde writes it (`pd`, `baseline`).
    pub fn name(self) -> &'static str {
        match self {
            LawForm::Pd => "pd",
            LawForm::Baseline => "baseline",
        }
    }
}

/// One listening link: follower `to` (1..=N) hears `from` (0 = the leader).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledLink {
    pub from: usize,
    pub to: usize,
    pub weight: f64,
}

/// A Gilbert–Elliott chain stepped once per cycle (one frame per link and cycle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BurstChain {
    pub good_to_bad: f64,
    pub bad_to_good: f64,
    pub loss_good: f64,
    pub loss_bad: f64,
}

/// The frames' arrival process over the listening links.
#[derive(Clone, Debug, PartialEq)]
pub struct Arrivals {
    /// P(link l's frame survives what is drawn afresh each cycle: the MAC, SNR errors).
    pub pass: Vec<f64>,
    /// P(l and m both survive it); symmetric, diagonal = `pass`.
    pub joint: DMatrix<f64>,
    /// The same GE chain on every link (`None`: no burst losses).
    pub burst: Option<BurstChain>,
}

/// The sampled closed loop of one modem scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledProblem {
    pub followers: usize,
    pub links: Vec<SampledLink>,
    /// T_c, s.
    pub cycle: f64,
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
    pub law: LawForm,
    pub arrivals: Arrivals,
}

/// The verdict: mean-square stable iff `radius < 1`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SampledVerdict {
    /// ρ of the second-moment operator: E|z_j|² ~ ρ^j.
    pub radius: f64,
    /// ρ^(1/T_c): the mean-square factor per second.
    pub per_second: f64,
    pub cycle: f64,
    pub mean_square_stable: bool,
    /// The pair of blocks (follower ids 1..=N of each block's first member) whose
    /// operator attains ρ.
    pub worst_pair: (usize, usize),
    /// Pair operators solved, and the largest one's dimension.
    pub pairs: usize,
    pub largest_operator: usize,
    pub law: LawForm,
}

impl SampledVerdict {
    /// May this run (docs §18): mean-square stable, or refused with ρ.
    pub fn run_verdict(&self) -> crate::RunVerdict {
        if self.mean_square_stable {
            crate::RunVerdict::Certified
        } else {
            crate::Reason::SampledUnstable { law: self.law, radius: self.radius }.into()
        }
    }
}

/// Largest pair operator solved densely (its Schur form).
pub const MAX_OPERATOR: usize = 1600;
/// Most GE links into one pair of blocks (2^k modes).
pub const MAX_BURST_LINKS: usize = 8;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SampledError {
    #[error("link {from}→{to}: {why}")]
    BadLink { from: usize, to: usize, why: String },
    #[error("{what} = {value} is not {want}")]
    BadValue { what: &'static str, value: f64, want: &'static str },
    #[error("arrivals: {0}")]
    BadArrivals(String),
    #[error("a pair of strongly connected blocks needs a second-moment operator of dimension {dim} (> {MAX_OPERATOR}): blocks of {a} and {b} followers with {bursty} bursty links; break the cycles of the union graph (rings) or drop the burst losses")]
    TooLarge { dim: usize, a: usize, b: usize, bursty: usize },
    #[error("the Schur form of a {0}-dimensional pair operator did not converge")]
    NoEigenvalues(usize),
}

impl SampledProblem {
    /// States per follower and axis: e, ė at E_j and E_{j−1}, and U_{j−1} when the γ
    /// term is present.
    pub fn states_per_follower(&self) -> usize {
        if self.has_acceleration_term() {
            5
        } else {
            4
        }
    }

    fn has_acceleration_term(&self) -> bool {
        self.law == LawForm::Pd && self.gamma != 0.0
    }

    pub fn validate(&self) -> Result<(), SampledError> {
        let finite_pos = |what, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SampledError::BadValue { what, value: v, want: "finite and > 0" })
            }
        };
        finite_pos("cycle", self.cycle)?;
        for (what, v) in [("alpha", self.alpha), ("beta", self.beta), ("gamma", self.gamma)] {
            if !v.is_finite() {
                return Err(SampledError::BadValue { what, value: v, want: "finite" });
            }
        }
        for l in &self.links {
            let bad = |why: &str| Err(SampledError::BadLink { from: l.from, to: l.to, why: why.into() });
            if l.to == 0 || l.to > self.followers {
                return bad("the receiver is not a follower 1..=N");
            }
            if l.from > self.followers || l.from == l.to {
                return bad("the sender is not another vehicle 0..=N");
            }
            if !(l.weight.is_finite() && l.weight > 0.0) {
                return bad("the weight is not finite and > 0");
            }
        }
        let a = &self.arrivals;
        let n = self.links.len();
        if a.pass.len() != n || a.joint.shape() != (n, n) {
            return Err(SampledError::BadArrivals(format!(
                "{n} links but {} pass probabilities and a {:?} joint matrix",
                a.pass.len(),
                a.joint.shape()
            )));
        }
        let prob = |v: f64| v.is_finite() && (-1e-12..=1.0 + 1e-12).contains(&v);
        for l in 0..n {
            if !prob(a.pass[l]) || (a.joint[(l, l)] - a.pass[l]).abs() > 1e-9 {
                return Err(SampledError::BadArrivals(format!(
                    "link {l}: pass {} / joint {}",
                    a.pass[l],
                    a.joint[(l, l)]
                )));
            }
            for m in 0..n {
                let j = a.joint[(l, m)];
                if !prob(j) || (j - a.joint[(m, l)]).abs() > 1e-9 || j > a.pass[l].min(a.pass[m]) + 1e-9 {
                    return Err(SampledError::BadArrivals(format!(
                        "P(links {l} and {m}) = {j} is not a joint probability"
                    )));
                }
            }
        }
        if let Some(g) = a.burst {
            for (what, v) in [
                ("good_to_bad", g.good_to_bad),
                ("bad_to_good", g.bad_to_good),
                ("loss_good", g.loss_good),
                ("loss_bad", g.loss_bad),
            ] {
                if !prob(v) {
                    return Err(SampledError::BadValue { what, value: v, want: "a probability" });
                }
            }
        }
        Ok(())
    }

    /// [S2]: A₀ and the A_l of one axis (dimension `states_per_follower()·N`).
    pub fn cycle_matrices(&self) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
        let d = self.states_per_follower();
        let n = d * self.followers;
        let t = self.cycle;
        let mut a0 = DMatrix::zeros(n, n);
        for f in 0..self.followers {
            let (p, v, pp, vp) = (d * f, d * f + 1, d * f + 2, d * f + 3);
            a0[(p, p)] = 1.0;
            a0[(p, v)] = t;
            a0[(v, v)] = 1.0;
            a0[(pp, p)] = 1.0;
            a0[(vp, v)] = 1.0;
        }
        let links = self
            .links
            .iter()
            .map(|l| {
                // The row of U_i this link contributes.
                let mut u = DVector::zeros(n);
                let r = d * (l.to - 1);
                u[r + 2] -= l.weight * self.alpha;
                u[r + 3] -= l.weight * self.beta;
                if l.from != 0 {
                    let s = d * (l.from - 1);
                    u[s + 2] += l.weight * self.alpha;
                    u[s + 3] += l.weight * self.beta;
                    if self.has_acceleration_term() {
                        u[r + 4] -= l.weight * self.gamma;
                        u[s + 4] += l.weight * self.gamma;
                    }
                }
                let mut a = DMatrix::zeros(n, n);
                for c in 0..n {
                    a[(r, c)] = 0.5 * t * t * u[c];
                    a[(r + 1, c)] = t * u[c];
                    if d == 5 {
                        a[(r + 4, c)] = u[c];
                    }
                }
                a
            })
            .collect();
        (a0, links)
    }

    /// The strongly connected blocks of the union graph (follower indices 0-based,
    /// senders first).
    pub fn blocks(&self) -> Vec<Vec<usize>> {
        let n = self.followers;
        let mut l1 = DMatrix::zeros(n, n);
        for l in self.links.iter().filter(|l| l.from != 0) {
            l1[(l.to - 1, l.from - 1)] -= l.weight;
            l1[(l.to - 1, l.to - 1)] += l.weight;
        }
        cascade::decompose(&[TopologyMode { l1, l2: DMatrix::zeros(n, n) }]).blocks
    }

    /// [S3]–[S4]: the Costa–Fragoso–Marques operator of the pair of follower sets
    /// (`rows`, `cols`), on vec(X_rc) stacked over the GE modes of the links into them.
    pub fn pair_operator(&self, rows: &[usize], cols: &[usize]) -> Result<DMatrix<f64>, SampledError> {
        let (a0, al) = self.cycle_matrices();
        self.pair_operator_with(&a0, &al, rows, cols)
    }

    fn pair_operator_with(
        &self,
        a0: &DMatrix<f64>,
        al: &[DMatrix<f64>],
        rows: &[usize],
        cols: &[usize],
    ) -> Result<DMatrix<f64>, SampledError> {
        let d = self.states_per_follower();
        let idx = |set: &[usize]| set.iter().flat_map(|&f| (0..d).map(move |k| d * f + k)).collect::<Vec<_>>();
        let (ri, ci) = (idx(rows), idx(cols));
        let sub = |m: &DMatrix<f64>, set: &[usize]| DMatrix::from_fn(set.len(), set.len(), |i, j| m[(set[i], set[j])]);
        // The links into either set.
        let into = |set: &[usize]| -> Vec<usize> {
            (0..self.links.len()).filter(|&l| set.contains(&(self.links[l].to - 1))).collect()
        };
        let mut rel: Vec<usize> = into(rows);
        for l in into(cols) {
            if !rel.contains(&l) {
                rel.push(l);
            }
        }
        rel.sort_unstable();
        let bursty = if self.arrivals.burst.is_some() { rel.len() } else { 0 };
        let modes = 1usize << bursty.min(MAX_BURST_LINKS + 1);
        let block = ri.len() * ci.len();
        let dim = block * modes;
        if bursty > MAX_BURST_LINKS || dim > MAX_OPERATOR {
            return Err(SampledError::TooLarge { dim, a: rows.len(), b: cols.len(), bursty });
        }
        let (a0r, a0c) = (sub(a0, &ri), sub(a0, &ci));
        let alr: Vec<DMatrix<f64>> = rel.iter().map(|&l| sub(&al[l], &ri)).collect();
        let alc: Vec<DMatrix<f64>> = rel.iter().map(|&l| sub(&al[l], &ci)).collect();
        let arr = &self.arrivals;
        let mut t = DMatrix::zeros(dim, dim);
        for h in 0..modes {
            // GE survival factor of each relevant link in mode h (bit k: link rel[k] bad).
            let g: Vec<f64> = (0..rel.len())
                .map(|k| match arr.burst {
                    None => 1.0,
                    Some(b) => 1.0 - if (h >> k) & 1 == 1 { b.loss_bad } else { b.loss_good },
                })
                .collect();
            let mu: Vec<f64> = (0..rel.len()).map(|k| arr.pass[rel[k]] * g[k]).collect();
            let mut mean_r = a0r.clone();
            let mut mean_c = a0c.clone();
            for k in 0..rel.len() {
                mean_r += &alr[k] * mu[k];
                mean_c += &alc[k] * mu[k];
            }
            // vec(A X Bᵀ) = (B ⊗ A) vec(X), column-major.
            let mut m = mean_c.kronecker(&mean_r);
            for k in 0..rel.len() {
                for q in 0..rel.len() {
                    let second = if k == q { mu[k] } else { arr.joint[(rel[k], rel[q])] * g[k] * g[q] };
                    let cov = second - mu[k] * mu[q];
                    if cov != 0.0 {
                        m += alc[q].kronecker(&alr[k]) * cov;
                    }
                }
            }
            for h2 in 0..modes {
                let mut p = 1.0;
                if let Some(b) = arr.burst {
                    for k in 0..bursty {
                        let (from_bad, to_bad) = ((h >> k) & 1 == 1, (h2 >> k) & 1 == 1);
                        let flip = if from_bad { b.bad_to_good } else { b.good_to_bad };
                        p *= if from_bad == to_bad { 1.0 - flip } else { flip };
                    }
                }
                if p != 0.0 {
                    t.view_mut((h2 * block, h * block), (block, block)).copy_from(&(&m * p));
                }
            }
        }
        Ok(t)
    }

    /// The verdict: ρ of the whole second-moment operator as the largest over the pairs
    /// of strongly connected blocks [S4].
    pub fn verdict(&self) -> Result<SampledVerdict, SampledError> {
        self.validate()?;
        let (a0, al) = self.cycle_matrices();
        let blocks = self.blocks();
        let mut best = (f64::NEG_INFINITY, (0, 0));
        let (mut pairs, mut largest) = (0, 0);
        for a in 0..blocks.len() {
            // The (b, a) operator is the (a, b) one under X ↦ Xᵀ: same spectrum.
            for b in a..blocks.len() {
                let t = self.pair_operator_with(&a0, &al, &blocks[a], &blocks[b])?;
                largest = largest.max(t.nrows());
                pairs += 1;
                let rho = spectral_radius(&t)?;
                if rho > best.0 {
                    best = (rho, (blocks[a][0] + 1, blocks[b][0] + 1));
                }
            }
        }
        let radius = best.0.max(0.0);
        Ok(SampledVerdict {
            radius,
            per_second: radius.powf(1.0 / self.cycle),
            cycle: self.cycle,
            mean_square_stable: radius < 1.0,
            worst_pair: best.1,
            pairs,
            largest_operator: largest,
            law: self.law,
        })
    }
}

/// Spectral radius of a real square matrix (real Schur form).
pub fn spectral_radius(m: &DMatrix<f64>) -> Result<f64, SampledError> {
    if m.nrows() == 0 {
        return Ok(0.0);
    }
    let schur =
        nalgebra::linalg::Schur::try_new(m.clone(), 1e-14, 100_000).ok_or(SampledError::NoEigenvalues(m.nrows()))?;
    Ok(schur.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Where the vehicles are at their slots and when they transmit: what the MAC's fates
/// depend on (docs/model.md, "The modem channel"; `formation::modem`).
#[derive(Clone, Debug, PartialEq)]
pub struct MacGeometry {
    /// Slot positions (x, y, z) of vehicles 0..=N, m.
    pub positions: Vec<[f64; 3]>,
    pub sound_speed: f64,
    pub max_range: f64,
    /// F, s.
    pub frame: f64,
    /// T_c, s.
    pub cycle: f64,
    pub timing: MacTiming,
}

#[derive(Clone, Debug, PartialEq)]
pub enum MacTiming {
    /// Each vehicle's send offset into the cycle (`None`: no slot, it never sends).
    Tdma { offsets: Vec<Option<f64>> },
    /// Every vehicle sends at a uniform offset in [0, window).
    Aloha { window: f64 },
}

/// "|t_u − t_v − shift| < F loses the frame": the form of every MAC loss of a link
/// whose sender is v (half-duplex: u the receiver; collision: u an interferer).
#[derive(Clone, Copy, Debug)]
struct Clash {
    u: usize,
    v: usize,
    shift: f64,
}

impl MacGeometry {
    fn distance(&self, a: usize, b: usize) -> f64 {
        let (p, q) = (self.positions[a], self.positions[b]);
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    }

    /// The clashes that lose link s → r's frame, or `None` if it is out of range.
    fn clashes(&self, link: &SampledLink) -> Option<Vec<Clash>> {
        let (s, r) = (link.from, link.to);
        let c = self.sound_speed;
        let d = self.distance(s, r);
        if d > self.max_range {
            return None;
        }
        // Half-duplex: r's own [t_r, t_r + F) against the arrival [t_s + d/c, … + F).
        let mut out = vec![Clash { u: r, v: s, shift: d / c }];
        // Collision: another in-range arrival at r, [t_q + d_qr/c, … + F).
        for q in 0..self.positions.len() {
            if q != s && q != r && self.distance(q, r) <= self.max_range {
                out.push(Clash { u: q, v: s, shift: d / c - self.distance(q, r) / c });
            }
        }
        Some(out)
    }

    /// P(each link survives the MAC) and P(both of two do): exact for TDMA (fixed
    /// times), for ALOHA an exact piecewise-polynomial integral for one link or two of
    /// one sender, and a Gauss–Legendre quadrature over the two send times for two
    /// links of different senders (§18).
    pub fn survival(&self, links: &[SampledLink]) -> (Vec<f64>, DMatrix<f64>) {
        let n = links.len();
        let mut joint = DMatrix::zeros(n, n);
        let clashes: Vec<Option<Vec<Clash>>> = links.iter().map(|l| self.clashes(l)).collect();
        match &self.timing {
            MacTiming::Tdma { offsets } => {
                let f = self.frame;
                let alive: Vec<f64> = links
                    .iter()
                    .zip(&clashes)
                    .map(|(l, cl)| {
                        let (Some(cl), Some(ts)) = (cl, offsets[l.from]) else { return 0.0 };
                        let late = ts + self.distance(l.from, l.to) / self.sound_speed + f > self.cycle + 1e-9;
                        let hit = cl.iter().any(|k| offsets[k.u].is_some_and(|tu| (tu - ts - k.shift).abs() < f));
                        if late || hit {
                            0.0
                        } else {
                            1.0
                        }
                    })
                    .collect();
                for l in 0..n {
                    for m in 0..n {
                        joint[(l, m)] = alive[l] * alive[m];
                    }
                }
                (alive, joint)
            }
            MacTiming::Aloha { window } => {
                let w = *window;
                for l in 0..n {
                    for m in l..n {
                        let (Some(cl), Some(cm)) = (&clashes[l], &clashes[m]) else { continue };
                        let mut all = cl.clone();
                        if l != m {
                            all.extend_from_slice(cm);
                        }
                        let (s1, s2) = (links[l].from, links[m].from);
                        let p = if s1 == s2 {
                            self.aloha_one_sender(s1, &all, w)
                        } else {
                            self.aloha_two_senders(s1, s2, &all, w)
                        };
                        joint[(l, m)] = p;
                        joint[(m, l)] = p;
                    }
                }
                ((0..n).map(|l| joint[(l, l)]).collect(), joint)
            }
        }
    }

    /// ∏ over the vehicles not fixed of the fraction of [0, w) their send time may take,
    /// given the fixed times; 0 if a clash among fixed ones fires.
    fn free_fraction(&self, clashes: &[Clash], fixed: &[(usize, f64)], w: f64) -> f64 {
        let f = self.frame;
        let time = |v: usize| fixed.iter().find(|x| x.0 == v).map(|x| x.1);
        let mut forbidden: Vec<Vec<(f64, f64)>> = vec![Vec::new(); self.positions.len()];
        for k in clashes {
            let tv = time(k.v).expect("a clash's sender is fixed");
            match time(k.u) {
                Some(tu) => {
                    if (tu - tv - k.shift).abs() < f {
                        return 0.0;
                    }
                }
                None => forbidden[k.u].push((tv + k.shift - f, tv + k.shift + f)),
            }
        }
        let mut prod = 1.0;
        for iv in forbidden.iter_mut().filter(|iv| !iv.is_empty()) {
            iv.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut lost = 0.0;
            let mut cur: Option<(f64, f64)> = None;
            for &(a, b) in iv.iter() {
                let (a, b) = (a.max(0.0), b.min(w));
                if a >= b {
                    continue;
                }
                match cur {
                    Some((ca, cb)) if a <= cb => cur = Some((ca, cb.max(b))),
                    Some((ca, cb)) => {
                        lost += cb - ca;
                        cur = Some((a, b));
                    }
                    None => cur = Some((a, b)),
                }
            }
            if let Some((ca, cb)) = cur {
                lost += cb - ca;
            }
            prod *= 1.0 - lost / w;
        }
        prod
    }

    /// One sender: the integrand in t_s is a polynomial between the points where a
    /// forbidden interval's end meets 0 or w, so Gauss–Legendre on each piece is exact.
    fn aloha_one_sender(&self, s: usize, clashes: &[Clash], w: f64) -> f64 {
        let f = self.frame;
        let mut cuts = vec![0.0, w];
        for k in clashes {
            for e in [k.shift - f, k.shift + f] {
                cuts.extend([-e, w - e]);
            }
        }
        cuts.retain(|c| (0.0..=w).contains(c));
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
        let (x, wt) = gauss_legendre(self.positions.len() / 2 + 2);
        let mut sum = 0.0;
        for pair in cuts.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            for (xi, wi) in x.iter().zip(&wt) {
                let t = 0.5 * (a + b) + 0.5 * (b - a) * xi;
                sum += 0.5 * (b - a) * wi * self.free_fraction(clashes, &[(s, t)], w);
            }
        }
        sum / w
    }

    /// Two senders: Gauss–Legendre on a grid of panels over (t_s, t_s'), the inner
    /// panels cut where a clash between the two fires or an interval end meets 0 or w.
    fn aloha_two_senders(&self, s1: usize, s2: usize, clashes: &[Clash], w: f64) -> f64 {
        let f = self.frame;
        let (x, wt) = gauss_legendre(6);
        // Outer cuts where a t_s-driven interval end meets 0 or w, each piece split in
        // panels (the kinks where inner cuts cross are not tracked: a quadrature).
        let mut outer = vec![0.0, w];
        for k in clashes.iter().filter(|k| k.v == s1) {
            for e in [k.shift - f, k.shift + f] {
                outer.extend([-e, w - e]);
            }
        }
        outer.retain(|c| (0.0..=w).contains(c));
        outer.sort_by(f64::total_cmp);
        outer.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
        let mut panels = Vec::new();
        for piece in outer.windows(2) {
            let count = ((piece[1] - piece[0]) / w * 48.0).ceil().max(1.0) as usize;
            let h = (piece[1] - piece[0]) / count as f64;
            panels.extend((0..count).map(|i| (piece[0] + i as f64 * h, h)));
        }
        let mut sum = 0.0;
        for &(start, h) in &panels {
            for (xi, wi) in x.iter().zip(&wt) {
                let t1 = start + h * (0.5 + 0.5 * xi);
                // Inner cuts: clashes between the two senders, and t_s2-driven interval
                // ends at 0 and w.
                let mut cuts = vec![0.0, w];
                for k in clashes {
                    if k.v == s2 {
                        for e in [k.shift - f, k.shift + f] {
                            cuts.extend([-e, w - e]);
                            // Against the intervals driven by t_s1.
                            for k1 in clashes.iter().filter(|k1| k1.v == s1 && k1.u == k.u) {
                                for e1 in [k1.shift - f, k1.shift + f] {
                                    cuts.push(t1 + e1 - e);
                                }
                            }
                        }
                        if k.u == s1 {
                            cuts.extend([t1 - k.shift - f, t1 - k.shift + f]);
                        }
                    }
                    if k.v == s1 && k.u == s2 {
                        cuts.extend([t1 + k.shift - f, t1 + k.shift + f]);
                    }
                }
                cuts.retain(|c| (0.0..=w).contains(c));
                cuts.sort_by(f64::total_cmp);
                cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
                let (y, wy) = gauss_legendre(self.positions.len() / 2 + 2);
                for pair in cuts.windows(2) {
                    let (a, b) = (pair[0], pair[1]);
                    for (yj, wj) in y.iter().zip(&wy) {
                        let t2 = 0.5 * (a + b) + 0.5 * (b - a) * yj;
                        let v = self.free_fraction(clashes, &[(s1, t1), (s2, t2)], w);
                        sum += 0.5 * h * wi * 0.5 * (b - a) * wj * v;
                    }
                }
            }
        }
        sum / (w * w)
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n; exact for degree 2n − 1).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                z
            } else {
                p1
            };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pm) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Per-link SNR survival (1 − PER_l) folded into MAC survival: SNR errors are drawn
/// independently per link.
pub fn with_noise(pass: Vec<f64>, joint: DMatrix<f64>, survive: &[f64]) -> (Vec<f64>, DMatrix<f64>) {
    let n = pass.len();
    let joint =
        DMatrix::from_fn(
            n,
            n,
            |l, m| if l == m { pass[l] * survive[l] } else { joint[(l, m)] * survive[l] * survive[m] },
        );
    ((0..n).map(|l| pass[l] * survive[l]).collect(), joint)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_link(q: f64, alpha: f64, beta: f64, t: f64) -> SampledProblem {
        SampledProblem {
            followers: 1,
            links: vec![SampledLink { from: 0, to: 1, weight: 1.0 }],
            cycle: t,
            alpha,
            beta,
            gamma: 0.0,
            law: LawForm::Pd,
            arrivals: Arrivals { pass: vec![q], joint: DMatrix::from_element(1, 1, q), burst: None },
        }
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let (x, w) = gauss_legendre(5);
        for k in 0..10 {
            let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(k)).sum();
            let want = if k % 2 == 1 { 0.0 } else { 2.0 / (k as f64 + 1.0) };
            assert!((got - want).abs() < 1e-14, "x^{k}: {got} vs {want}");
        }
    }

    #[test]
    fn one_follower_one_link_lossless_has_the_closed_form_roots() {
        // det(λ²I − λΦ + ΓK) = λ(λ³ − 2λ² + (1 + a + b)λ + a − b), a = T²α/2, b = Tβ
        // (§18); a = 1/72, b = 7/24 give (λ − 1/2)(λ − 2/3)(λ − 5/6): ρ(A) = 5/6,
        // ρ(A ⊗ A) = 25/36. (Distinct roots on purpose: a triple root, e.g. a = 1/54,
        // b = 17/54 → (λ − 2/3)³, is a Jordan block of size 5 in A ⊗ A, whose computed
        // eigenvalue is only good to ~ε^(1/5) ≈ 1e-3: measured 0.44528 for 4/9.)
        let t = 20.0;
        let p = one_link(1.0, 2.0 / 72.0 / (t * t), 7.0 / 24.0 / t, t);
        let (a0, al) = p.cycle_matrices();
        let rho_a = spectral_radius(&(&a0 + &al[0])).unwrap();
        assert!((rho_a - 5.0 / 6.0).abs() < 1e-10, "{rho_a}");
        let v = p.verdict().unwrap();
        assert!((v.radius - 25.0 / 36.0).abs() < 1e-10, "{}", v.radius);
        assert!((v.per_second - (25.0f64 / 36.0).powf(1.0 / t)).abs() < 1e-12);
        assert!(v.mean_square_stable);
    }

    #[test]
    fn the_moment_formula_is_the_two_mode_enumeration() {
        // Bernoulli(q) arrivals: CFM with two modes (link down, up) and the i.i.d.
        // transition matrix [[1−q, q], [1−q, q]] has the same radius as Ā⊗Ā + q(1−q) A₁⊗A₁.
        let t = 20.0;
        for q in [0.2, 0.5, 0.9] {
            let p = one_link(q, 1e-4, 0.015, t);
            let (a0, al) = p.cycle_matrices();
            let up = &a0 + &al[0];
            let k = |a: &DMatrix<f64>| a.kronecker(a);
            let n2 = 16;
            let mut cfm = DMatrix::zeros(2 * n2, 2 * n2);
            for (to, pto) in [(0, 1.0 - q), (1, q)] {
                cfm.view_mut((to * n2, 0), (n2, n2)).copy_from(&(k(&a0) * pto));
                cfm.view_mut((to * n2, n2), (n2, n2)).copy_from(&(k(&up) * pto));
            }
            let want = spectral_radius(&cfm).unwrap();
            let got = p.verdict().unwrap().radius;
            assert!((got - want).abs() < 1e-9 * want.max(1.0), "q {q}: {got} vs {want}");
        }
    }

    #[test]
    fn ge_modes_lump_exactly() {
        // A chain 0→1→2 with bursts: the pair decomposition (pairs of one follower,
        // their own links' GE modes) against the whole operator over all 4 GE modes.
        let g = BurstChain { good_to_bad: 0.2, bad_to_good: 0.5, loss_good: 0.05, loss_bad: 0.9 };
        let p = SampledProblem {
            followers: 2,
            links: vec![SampledLink { from: 0, to: 1, weight: 1.0 }, SampledLink { from: 1, to: 2, weight: 1.0 }],
            cycle: 20.0,
            alpha: 2e-4,
            beta: 0.02,
            gamma: 0.1,
            law: LawForm::Pd,
            arrivals: Arrivals {
                pass: vec![0.9, 0.8],
                joint: DMatrix::from_row_slice(2, 2, &[0.9, 0.75, 0.75, 0.8]),
                burst: Some(g),
            },
        };
        let whole = spectral_radius(&p.pair_operator(&[0, 1], &[0, 1]).unwrap()).unwrap();
        let v = p.verdict().unwrap();
        assert_eq!(v.pairs, 3);
        assert!((v.radius - whole).abs() < 1e-9, "{} vs {whole}", v.radius);
    }
}
