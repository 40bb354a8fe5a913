//! The Lyapunov–Krasovskii functional and its LMIs (docs/certification.md §4).
//!
//! Augmented vector `ξ = [x(t); x(t−τ); x(t−h); v̇(t−τ)]` (`x(t−h)` only in the
//! reciprocally convex form [`LmiForm::ReciprocallyConvex`], `v̇(t−τ)` only when some
//! `C_k ≠ 0`), `ẋ(t) = Γ_k ξ` with `Γ_k = [A  B_k  (0)  C_k Jᵀ]`.
//!
//! Functional in mode `k` (eq. (F) of the docs):
//! ```text
//! V = xᵀP_k x + ∫_{t−τ}^t xᵀQ1 x + ∫_{t−h}^t xᵀQ2 x + ∫_{t−τ}^t ẋᵀS ẋ
//!       + h ∫_{−h}^0 ∫_{t+θ}^t ẋᵀR ẋ ds dθ
//! ```
//! (`Q1`, `S` only for `DelayRate::Bounded`). Its weak infinitesimal generator,
//! with Jensen + reciprocally convex bound, is `ξᵀ Φ_k ξ` with (eq. (Φ))
//! ```text
//! Φ_k = He(e1ᵀ P_k Γ_k) + e1ᵀ(Σ_j λ_kj P_j + Q1 + Q2)e1 − (1−r) e2ᵀQ1e2 − e3ᵀQ2e3
//!     + Γ_kᵀ(S + h²R)Γ_k − (1−r) e4ᵀ S e4 − Ψᵀ [R X; Xᵀ R] Ψ,   Ψ = [e1−e2; e2−e3].
//! ```
//! The Jensen form [`LmiForm::Jensen`] (docs §4.3, eq. (ΦJ)) drops `x(t−h)`, `Q2`, `X`:
//! ```text
//! ΦJ_k = He(e1ᵀ P_k Γ_k) + e1ᵀ(Σ_j λ_kj P_j + Q1)e1 − (1−r) e2ᵀQ1e2
//!      + Γ_kᵀ(S + h²R)Γ_k − (1−r) e4ᵀ S e4 − (e1−e2)ᵀ R (e1−e2).
//! ```
//! Two representations are kept on purpose: [`Lmi::terms`] (used to assemble
//! the SDP) and [`Decision::phi`] (direct matrix formula, used by the
//! independent check), so an assembly or packing bug cannot certify itself.

use nalgebra::DMatrix;

use crate::packing::tri_index;
use crate::problem::{DelayRate, LmiForm, Variant};
use crate::system::ErrorSystem;

/// Index of a matrix decision variable in [`Layout::blocks`].
pub type VarId = usize;

/// Shape of a matrix decision variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Symmetric `n×n`: `n(n+1)/2` scalars `X_ab`, `a ≤ b` (column-major upper).
    Sym(usize),
    /// Full `n×n`: `n²` scalars, column-major.
    Full(usize),
}

impl Shape {
    pub fn scalars(self) -> usize {
        match self {
            Shape::Sym(n) => n * (n + 1) / 2,
            Shape::Full(n) => n * n,
        }
    }
    pub fn n(self) -> usize {
        match self {
            Shape::Sym(n) | Shape::Full(n) => n,
        }
    }
}

/// One LMI mode: `(index into the system's modes, its P block, Markov weights
/// `(P_j block, λ_kj)`)`.
pub type LmiMode = (usize, VarId, Vec<(VarId, f64)>);

/// One matrix decision variable and where its scalars start in `x`.
#[derive(Clone, Debug)]
pub struct Block {
    pub name: String,
    pub shape: Shape,
    pub offset: usize,
    /// Included in the trace normalisation `Σ tr = 1`.
    pub in_trace: bool,
}

/// `c · He(Lᵀ X M) = c (Lᵀ X M + Mᵀ Xᵀ L)`, `L, M` of size `n_var × dim`.
#[derive(Clone, Debug)]
pub struct Term {
    pub var: VarId,
    pub l: DMatrix<f64>,
    pub m: DMatrix<f64>,
    pub c: f64,
}

/// A constraint `F(x) ⪰ t·I` with `F(x) = Σ terms` (linear, no constant).
#[derive(Clone, Debug)]
pub struct Lmi {
    pub name: String,
    pub dim: usize,
    pub terms: Vec<Term>,
    /// For `Φ_k`: its index in [`Layout::modes`].
    pub mode: Option<usize>,
}

/// Which variables exist and the constraint list, for one variant.
#[derive(Clone, Debug)]
pub struct Layout {
    pub blocks: Vec<Block>,
    /// Index of the margin scalar `t` in `x` (the last one).
    pub t_index: usize,
    pub lmis: Vec<Lmi>,
    /// Block ids.
    pub p: Vec<VarId>,
    pub q1: Option<VarId>,
    pub q2: Option<VarId>,
    pub s: Option<VarId>,
    pub r: VarId,
    pub x: Option<VarId>,
    /// The blocks of ξ.
    pub xi: Xi,
    /// For each mode of the condition (all of them, also those whose LMI symmetry makes
    /// redundant): `(index into system modes, P block, Markov weights over P blocks)`.
    pub modes: Vec<LmiMode>,
    /// Solver column of each scalar (`cols[i]` for scalar `i`, `t` last): scalars tied
    /// by symmetry share a column (docs §6.1); without symmetry `cols[i] = i`.
    pub cols: Vec<usize>,
    /// Order of the symmetry group used (1 = none).
    pub group_order: usize,
}

impl Layout {
    /// Number of solver unknowns (after symmetry tying).
    pub fn n_scalars(&self) -> usize {
        self.cols[self.t_index] + 1
    }
    /// The single-variable constraints `Q1, Q2, S ⪰ tI` (those present).
    pub fn psd_vars(&self) -> Vec<VarId> {
        [self.q1, self.q2, self.s].into_iter().flatten().collect()
    }
}

/// Blocks of `ξ`: `x(t), x(t−τ)` (size `n`), `x(t−h)` (size `n`, only with
/// `with_h`), `v̇(t−τ)` (size `n/2`, only if `neutral`; only the velocity half of
/// `Ė(t−τ)` enters, `C = [0 0; 0 ∗]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Xi {
    pub n: usize,
    pub with_h: bool,
    pub neutral: bool,
}

impl Xi {
    pub fn sizes(&self) -> Vec<usize> {
        let mut v = vec![self.n, self.n];
        if self.with_h {
            v.push(self.n);
        }
        if self.neutral {
            v.push(self.n / 2);
        }
        v
    }
    pub fn dim(&self) -> usize {
        self.sizes().iter().sum()
    }
    /// Index of the `x(t−h)` block.
    pub fn h(&self) -> Option<usize> {
        self.with_h.then_some(2)
    }
    /// Index of the `v̇(t−τ)` block.
    pub fn w(&self) -> Option<usize> {
        self.neutral.then_some(if self.with_h { 3 } else { 2 })
    }
    /// Offset of block `i` in `ξ`.
    pub fn offset(&self, i: usize) -> usize {
        self.sizes()[..i].iter().sum()
    }
    /// Block selector `e_i` (`size_i × dim`).
    pub fn sel(&self, i: usize) -> DMatrix<f64> {
        let sizes = self.sizes();
        let off = self.offset(i);
        DMatrix::from_fn(sizes[i], self.dim(), |a, b| if b == off + a { 1.0 } else { 0.0 })
    }
    /// `Γ_k = [A  B_k  (0)  (C_k Jᵀ)]`: `ẋ(t) = Γ_k ξ`.
    pub fn gamma(&self, a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> DMatrix<f64> {
        let n = self.n;
        let mut g = DMatrix::zeros(n, self.dim());
        g.view_mut((0, 0), (n, n)).copy_from(a);
        g.view_mut((0, n), (n, n)).copy_from(b);
        if let Some(w) = self.w() {
            debug_assert!(c.columns(0, n / 2).amax() == 0.0, "C acts on velocities only");
            g.view_mut((0, self.offset(w)), (n, n / 2)).copy_from(&(c * vel_sel(n).transpose()));
        }
        g
    }
}

/// Decision data of the functional for a fixed system, variant and delay.
#[derive(Clone, Debug)]
pub struct Setup<'a> {
    pub sys: &'a ErrorSystem,
    pub rates: &'a DMatrix<f64>,
    pub h: f64,
    pub rate: DelayRate,
    pub variant: Variant,
    /// The neutral term is delivered with a *constant* delay (`Ė(t − h_n)`,
    /// `h_n` any value) instead of `Ė(t − τ(t))` (docs §5.1).
    pub neutral_constant: bool,
    /// Bound of the integral term (docs §4.3).
    pub form: LmiForm,
    /// Use the symmetries of the mode set (docs §6.1; Markov variant only).
    pub symmetry: bool,
    /// `ξ` has the `v̇(t−τ)` block (and the functional its `S` term). Normally "some
    /// `C_k ≠ 0`"; a block of a cascade keeps it even without its own neutral term when
    /// the whole formation has one (docs §14), so the blocks fit together.
    pub neutral: bool,
}

/// `J = [0 I]`: velocity half of the state (`n/2 × n`). With `⊗ I_m` the
/// velocity coordinates are still the second half.
pub fn vel_sel(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n / 2, n, |a, b| if b == n / 2 + a { 1.0 } else { 0.0 })
}

impl<'a> Setup<'a> {
    /// The setup of `certify` for a problem, its variant system and options.
    pub fn new(p: &'a crate::CertifyProblem, sys: &'a ErrorSystem, o: &crate::Options) -> Self {
        Setup {
            sys,
            rates: &p.rates,
            h: p.h_d,
            rate: p.r,
            variant: o.variant,
            neutral_constant: o.neutral_constant_delay,
            form: o.form,
            symmetry: o.symmetry,
            neutral: sys.is_neutral(),
        }
    }

    /// Rate factor `r_n` of the `S` term: `τ̇ ≤ r` for `Ė(t−τ)`, 0 for a constant delay.
    pub fn neutral_rate(&self) -> f64 {
        match (self.neutral_constant, self.rate) {
            (true, _) => 0.0,
            (false, DelayRate::Bounded(r)) => r,
            (false, DelayRate::Unbounded) => 1.0,
        }
    }

    /// Rate factor of the `Q1` term (`1` = no negative contribution: `Q1` is dropped).
    fn q1_rate(&self) -> f64 {
        match self.rate {
            DelayRate::Bounded(r) => r,
            DelayRate::Unbounded => 1.0,
        }
    }

    /// The blocks of `ξ` for this setup.
    pub fn xi(&self) -> Xi {
        Xi { n: self.sys.dim(), with_h: self.form == LmiForm::ReciprocallyConvex, neutral: self.neutral }
    }

    /// Modes entering LMIs (indices into the system's modes).
    fn lmi_modes(&self) -> Vec<usize> {
        match self.variant {
            Variant::Markov | Variant::Common => (0..self.sys.modes.len()).collect(),
            Variant::FixedUnion | Variant::FixedMode(_) => vec![0],
        }
    }

    /// Builds variables and constraints (docs §4, eqs. (Φ)/(ΦJ), (C1)–(C3)).
    pub fn layout(&self) -> Layout {
        self.build_layout(true)
    }

    /// The variables and modes of [`Setup::layout`] without the LMI terms: all the
    /// independent check ([`crate::check`]) reads. The terms hold dense `n × dim`
    /// selectors per mode, too much memory for a large cascade (docs §14).
    pub fn check_layout(&self) -> Layout {
        self.build_layout(false)
    }

    fn build_layout(&self, with_terms: bool) -> Layout {
        let n = self.sys.dim();
        let bounded = matches!(self.rate, DelayRate::Bounded(_));
        let xi = self.xi();
        let dim = xi.dim();
        let jv = vel_sel(n);
        let mut blocks: Vec<Block> = Vec::new();
        let mut off = 0;
        let mut add = |name: String, shape: Shape, in_trace: bool, blocks: &mut Vec<Block>| {
            blocks.push(Block { name, shape, offset: off, in_trace });
            off += shape.scalars();
            blocks.len() - 1
        };
        let lmi_modes = self.lmi_modes();
        let p: Vec<VarId> = match self.variant {
            Variant::Markov => {
                (0..lmi_modes.len()).map(|k| add(format!("P{}", k + 1), Shape::Sym(n), true, &mut blocks)).collect()
            }
            _ => vec![add("P".into(), Shape::Sym(n), true, &mut blocks)],
        };
        let q1 = bounded.then(|| add("Q1".into(), Shape::Sym(n), true, &mut blocks));
        let q2 = xi.with_h.then(|| add("Q2".into(), Shape::Sym(n), true, &mut blocks));
        let s = (xi.neutral && (bounded || self.neutral_constant))
            .then(|| add("S".into(), Shape::Sym(n / 2), true, &mut blocks));
        let rv = add("R".into(), Shape::Sym(n), true, &mut blocks);
        let xv = xi.with_h.then(|| add("X".into(), Shape::Full(n), false, &mut blocks));
        let t_index = off;
        let (r, rn) = (self.q1_rate(), self.neutral_rate());
        // Symmetry (docs §6.1): tie scalars, keep one Φ_k (and P_k ⪰ tI) per orbit of modes.
        let auts =
            if self.symmetry && self.variant == Variant::Markov { automorphisms(self.sys, self.rates) } else { vec![] };
        let mut parent: Vec<usize> = (0..=t_index).collect();
        let mut orbit_rep: Vec<usize> = (0..lmi_modes.len()).collect();
        for (perm, sigma) in &auts {
            for (k, r) in orbit_rep.iter_mut().enumerate() {
                *r = (*r).min(sigma[k]);
            }
            let perm_v: Vec<usize> = perm[n / 2..].iter().map(|&i| i - n / 2).collect();
            for (bi, blk) in blocks.iter().enumerate() {
                let target = match p.iter().position(|&pk| pk == bi) {
                    Some(k) => &blocks[p[sigma[k]]],
                    None => blk,
                };
                let pm: &[usize] = if blk.shape.n() == n { perm } else { &perm_v };
                let m = blk.shape.n();
                for j in 0..m {
                    for i in 0..m {
                        let (src, dst) = match blk.shape {
                            Shape::Sym(_) if i > j => continue,
                            Shape::Sym(_) => (
                                blk.offset + tri_index(i, j),
                                target.offset + tri_index(pm[i].min(pm[j]), pm[i].max(pm[j])),
                            ),
                            Shape::Full(_) => (blk.offset + j * m + i, target.offset + pm[j] * m + pm[i]),
                        };
                        let (a, b) = (find(&mut parent, src), find(&mut parent, dst));
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        let mut cols = vec![0; t_index + 1];
        let mut next = 0;
        for i in 0..=t_index {
            let root = find(&mut parent, i);
            cols[i] = if root == i {
                next += 1;
                next - 1
            } else {
                cols[root]
            };
        }

        let e: Vec<DMatrix<f64>> = (0..xi.sizes().len()).map(|i| xi.sel(i)).collect();
        let h2 = self.h * self.h;
        let d1 = &e[0] - &e[1];
        let mut lmis = Vec::new();
        let mut modes = Vec::new();
        for (idx, &k) in lmi_modes.iter().enumerate() {
            let pk = if self.variant == Variant::Markov { p[idx] } else { p[0] };
            // Markov weights Σ_j λ_kj P_j (only mode-dependent P; else Σ_j λ_kj = 0).
            let markov: Vec<(VarId, f64)> = if self.variant == Variant::Markov {
                (0..lmi_modes.len())
                    .filter(|&j| self.rates[(k, j)] != 0.0)
                    .map(|j| (p[j], self.rates[(k, j)]))
                    .collect()
            } else {
                vec![]
            };
            if !(with_terms && orbit_rep[idx] == idx) {
                modes.push((k, pk, markov));
                continue;
            }
            let (b, c) = &self.sys.modes[k];
            let g = xi.gamma(&self.sys.a, b, c);
            // F = −Φ_k (terms c·He(Lᵀ X M); c = −½ for a quadratic form +LᵀXL).
            let quad =
                |var: VarId, l: &DMatrix<f64>, coef: f64| Term { var, l: l.clone(), m: l.clone(), c: -0.5 * coef };
            let mut t = vec![Term { var: pk, l: e[0].clone(), m: g.clone(), c: -1.0 }];
            for &(pj, lam) in &markov {
                t.push(quad(pj, &e[0], lam));
            }
            if let Some(q1) = q1 {
                t.push(quad(q1, &e[0], 1.0));
                t.push(quad(q1, &e[1], -(1.0 - r)));
            }
            if let (Some(q2), Some(ih)) = (q2, xi.h()) {
                t.push(quad(q2, &e[0], 1.0));
                t.push(quad(q2, &e[ih], -1.0));
            }
            if let (Some(s), Some(iw)) = (s, xi.w()) {
                t.push(quad(s, &(&jv * &g), 1.0));
                t.push(quad(s, &e[iw], -(1.0 - rn)));
            }
            t.push(quad(rv, &g, h2));
            t.push(quad(rv, &d1, -1.0));
            if let (Some(xv), Some(ih)) = (xv, xi.h()) {
                let d2 = &e[1] - &e[ih];
                t.push(quad(rv, &d2, -1.0));
                t.push(Term { var: xv, l: d1.clone(), m: d2, c: 1.0 });
            }
            lmis.push(Lmi { name: format!("Phi{}", k + 1), dim, terms: t, mode: Some(idx) });
            modes.push((k, pk, markov));
        }
        let eye = |m: usize| DMatrix::<f64>::identity(m, m);
        let reps = p.iter().enumerate().filter(|&(k, _)| p.len() == 1 || orbit_rep[k] == k).map(|(_, &v)| v);
        let layout_psd: Vec<VarId> = reps.chain([q1, q2, s].into_iter().flatten()).collect();
        let layout_psd = if with_terms { layout_psd } else { vec![] };
        for v in layout_psd {
            let ev = eye(blocks[v].shape.n());
            lmis.push(Lmi {
                name: blocks[v].name.clone(),
                dim: ev.nrows(),
                terms: vec![Term { var: v, l: ev.clone(), m: ev, c: 0.5 }],
                mode: None,
            });
        }
        match xv {
            _ if !with_terms => {}
            // [R X; Xᵀ R] ⪰ t I  (reciprocally convex condition [C3]).
            Some(xv) => {
                let top = DMatrix::from_fn(n, 2 * n, |a, b| if b == a { 1.0 } else { 0.0 });
                let bot = DMatrix::from_fn(n, 2 * n, |a, b| if b == n + a { 1.0 } else { 0.0 });
                lmis.push(Lmi {
                    name: "[R X; X' R]".into(),
                    dim: 2 * n,
                    terms: vec![
                        Term { var: rv, l: top.clone(), m: top.clone(), c: 0.5 },
                        Term { var: rv, l: bot.clone(), m: bot.clone(), c: 0.5 },
                        Term { var: xv, l: top, m: bot, c: 1.0 },
                    ],
                    mode: None,
                });
            }
            // R ⪰ t I.
            None => lmis.push(Lmi {
                name: "R".into(),
                dim: n,
                terms: vec![Term { var: rv, l: eye(n), m: eye(n), c: 0.5 }],
                mode: None,
            }),
        }
        let group_order = auts.len().max(1);
        Layout { blocks, t_index, lmis, p, q1, q2, s, r: rv, x: xv, xi, modes, cols, group_order }
    }
}

/// Decoded decision matrices.
#[derive(Clone, Debug)]
pub struct Decision {
    pub mats: Vec<DMatrix<f64>>,
    pub t: f64,
}

/// The decision blocks read from a vector of their scalars (each block from its
/// `offset`: a symmetric block as its upper triangle column by column, a full block
/// column-major); shared by this functional and [`crate::legendre`].
pub(crate) fn block_matrices(blocks: &[Block], x: &[f64]) -> Vec<DMatrix<f64>> {
    blocks
        .iter()
        .map(|b| match b.shape {
            Shape::Sym(n) => {
                let mut m = DMatrix::zeros(n, n);
                let mut k = b.offset;
                for j in 0..n {
                    for i in 0..=j {
                        m[(i, j)] = x[k];
                        m[(j, i)] = x[k];
                        k += 1;
                    }
                }
                m
            }
            Shape::Full(n) => DMatrix::from_column_slice(n, n, &x[b.offset..b.offset + n * n]),
        })
        .collect()
}

impl Decision {
    /// Reads the solver vector `x` (one entry per solver column) back into matrices.
    pub fn from_x(layout: &Layout, x: &[f64]) -> Self {
        let x: Vec<f64> = layout.cols.iter().map(|&c| x[c]).collect();
        let mats = block_matrices(&layout.blocks, &x);
        Decision { mats, t: x[layout.t_index] }
    }

    /// The matrices that must be positive definite besides the `P_k`, by name:
    /// `Q1, Q2, S` (those present) and `[R X; Xᵀ R]` (or `R` in the Jensen form).
    pub fn psd_blocks(&self, layout: &Layout) -> Vec<(String, DMatrix<f64>)> {
        let mut out: Vec<(String, DMatrix<f64>)> =
            layout.psd_vars().into_iter().map(|v| (layout.blocks[v].name.clone(), self.mats[v].clone())).collect();
        let rr = &self.mats[layout.r];
        match layout.x {
            Some(x) => {
                let n = rr.nrows();
                let mut rx = DMatrix::zeros(2 * n, 2 * n);
                rx.view_mut((0, 0), (n, n)).copy_from(rr);
                rx.view_mut((n, n), (n, n)).copy_from(rr);
                rx.view_mut((0, n), (n, n)).copy_from(&self.mats[x]);
                rx.view_mut((n, 0), (n, n)).copy_from(&self.mats[x].transpose());
                out.push(("[R X; X' R]".into(), rx));
            }
            None => out.push(("R".into(), rr.clone())),
        }
        out
    }

    /// `Φ_k` of eq. (Φ) / (ΦJ) by direct block algebra (independent of [`Lmi::terms`]).
    pub fn phi(&self, setup: &Setup, layout: &Layout, lmi_mode: usize) -> DMatrix<f64> {
        let n = setup.sys.dim();
        let xi = layout.xi;
        let (k, pk, markov) = &layout.modes[lmi_mode];
        let (b, c) = &setup.sys.modes[*k];
        let a = &setup.sys.a;
        let r = setup.q1_rate();
        let z = DMatrix::<f64>::zeros(n, n);
        let sizes = xi.sizes();
        let jv = vel_sel(n);
        let p = &self.mats[*pk];
        let rr = &self.mats[layout.r];
        let q1 = layout.q1.map_or(z.clone(), |v| self.mats[v].clone());
        let s = layout.s.map_or(DMatrix::zeros(n / 2, n / 2), |v| self.mats[v].clone());
        let mut phi = DMatrix::zeros(xi.dim(), xi.dim());
        // Adds block (i, j) and, off the diagonal, its transpose at (j, i).
        let mut put = |i: usize, j: usize, m: &DMatrix<f64>| {
            let mut v = phi.view_mut((xi.offset(i), xi.offset(j)), (sizes[i], sizes[j]));
            v += m;
            if i != j {
                let mut v = phi.view_mut((xi.offset(j), xi.offset(i)), (sizes[j], sizes[i]));
                v += m.transpose();
            }
        };
        let lam_p = markov.iter().fold(z.clone(), |acc, &(pj, l)| acc + &self.mats[pj] * l);
        // He(e1ᵀPΓ) on blocks (1,1), (1,2), (1,w); −(e1−e2)ᵀR(e1−e2); Q1, ΣλP.
        let pa = p * a;
        put(0, 0, &(&pa + pa.transpose() + &lam_p + &q1 - rr));
        put(0, 1, &(p * b + rr));
        put(1, 1, &(-&q1 * (1.0 - r) - rr));
        if let Some(ih) = xi.h() {
            // Reciprocally convex part: −(e2−e3)ᵀR(e2−e3) − He((e1−e2)ᵀX(e2−e3)), Q2.
            let q2 = &self.mats[layout.q2.expect("Q2 with x(t−h)")];
            let xx = &self.mats[layout.x.expect("X with x(t−h)")];
            put(0, 0, q2);
            put(0, 1, &-xx);
            put(0, ih, xx);
            put(1, 1, &(-rr + xx + xx.transpose()));
            put(1, ih, &(rr - xx));
            put(ih, ih, &(-q2 - rr));
        }
        if let Some(iw) = xi.w() {
            put(0, iw, &(p * c * jv.transpose()));
            put(iw, iw, &(-&s * (1.0 - setup.neutral_rate())));
        }
        // Γᵀ (JᵀSJ + h²R) Γ: the weight of ẋ(t).
        let w = jv.transpose() * &s * &jv + rr * (setup.h * setup.h);
        let g = xi.gamma(a, b, c);
        phi += g.transpose() * w * &g;
        phi
    }
}

/// Symmetries of the Markov-jump system (docs §6.1): pairs `(π, σ)` of a state
/// permutation `π` of the form `(π_f on the positions, the same π_f on the
/// velocities)` and a mode permutation `σ` with `T A Tᵀ = A`, `T B_k Tᵀ = B_σ(k)`,
/// `T C_k Tᵀ = C_σ(k)` and `λ_σ(k)σ(j) = λ_kj` (`T` the permutation matrix of `π`).
/// Includes the identity; only searched for up to 8 position coordinates (8! maps).
pub fn automorphisms(sys: &ErrorSystem, rates: &DMatrix<f64>) -> Vec<(Vec<usize>, Vec<usize>)> {
    let n = sys.dim();
    let nf = n / 2;
    let nm = sys.modes.len();
    let id = ((0..n).collect(), (0..nm).collect());
    if nf > 8 || nm < 2 {
        return vec![id];
    }
    // T M Tᵀ at (π a, π b) equals M at (a, b).
    let conj = |m: &DMatrix<f64>, p: &[usize]| {
        let mut out = DMatrix::zeros(m.nrows(), m.ncols());
        for a in 0..m.nrows() {
            for b in 0..m.ncols() {
                out[(p[a], p[b])] = m[(a, b)];
            }
        }
        out
    };
    let mut out = Vec::new();
    let mut pf: Vec<usize> = (0..nf).collect();
    loop {
        let p: Vec<usize> = (0..n).map(|i| if i < nf { pf[i] } else { nf + pf[i - nf] }).collect();
        let mut sigma = Vec::with_capacity(nm);
        let ok_a = conj(&sys.a, &p) == sys.a;
        for (b, c) in sys.modes.iter().filter(|_| ok_a) {
            let (tb, tc) = (conj(b, &p), conj(c, &p));
            match sys.modes.iter().position(|(b2, c2)| *b2 == tb && *c2 == tc) {
                Some(j) if !sigma.contains(&j) => sigma.push(j),
                _ => break,
            }
        }
        if sigma.len() == nm && (0..nm).all(|k| (0..nm).all(|j| rates[(sigma[k], sigma[j])] == rates[(k, j)])) {
            out.push((p, sigma));
        }
        if !next_permutation(&mut pf) {
            break;
        }
    }
    out
}

/// Lexicographically next permutation; `false` after the last one.
fn next_permutation(v: &mut [usize]) -> bool {
    let Some(i) = (1..v.len()).rev().find(|&i| v[i - 1] < v[i]) else { return false };
    let j = (i..v.len()).rev().find(|&j| v[j] > v[i - 1]).expect("exists since v[i-1] < v[i]");
    v.swap(i - 1, j);
    v[i..].reverse();
    true
}

/// Union–find over scalar indices.
fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}
