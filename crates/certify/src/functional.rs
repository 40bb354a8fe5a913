//! The Lyapunov–Krasovskii functional and its LMIs (docs/certification.md §4).
//!
//! Augmented vector `ξ = [x(t); x(t−τ); x(t−h); ẋ(t−τ)]` (the last block only
//! when some `C_k ≠ 0`), `ẋ(t) = Γ_k ξ` with `Γ_k = [A  B_k  0  C_k]`.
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
//! Two representations are kept on purpose: [`Lmi::terms`] (used to assemble
//! the SDP) and [`Decision::phi`] (direct matrix formula, used by the
//! independent check), so an assembly or packing bug cannot certify itself.

use nalgebra::DMatrix;

use crate::problem::{DelayRate, Variant};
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
    pub q2: VarId,
    pub s: Option<VarId>,
    pub r: VarId,
    pub x: VarId,
    /// Number of ξ blocks (3 without neutral term, 4 with).
    pub nb: usize,
    /// For each LMI mode: `(index into system modes, P block, Markov weights over P blocks)`.
    pub modes: Vec<LmiMode>,
}

impl Layout {
    pub fn n_scalars(&self) -> usize {
        self.t_index + 1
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
}

impl Setup<'_> {
    /// Rate factor `r_n` of the `S` term: `τ̇ ≤ r` for `Ė(t−τ)`, 0 for a constant delay.
    pub fn neutral_rate(&self) -> f64 {
        match (self.neutral_constant, self.rate) {
            (true, _) => 0.0,
            (false, DelayRate::Bounded(r)) => r,
            (false, DelayRate::Unbounded) => 1.0,
        }
    }
}

/// Block sizes of `ξ`: `x(t), x(t−τ), x(t−h)` of size `n`, then `v̇(t−τ)` of
/// size `n/2` (only the velocity half of `Ė(t−τ)` enters, `C = [0 0; 0 ∗]`).
pub fn xi_sizes(n: usize, nb: usize) -> Vec<usize> {
    (0..nb).map(|i| if i < 3 { n } else { n / 2 }).collect()
}

/// Block selector `e_i` (`size_i × Σ sizes`).
pub fn sel(i: usize, sizes: &[usize]) -> DMatrix<f64> {
    let off: usize = sizes[..i].iter().sum();
    let dim: usize = sizes.iter().sum();
    DMatrix::from_fn(sizes[i], dim, |a, b| if b == off + a { 1.0 } else { 0.0 })
}

/// `J = [0 I]`: velocity half of the state (`n/2 × n`). With `⊗ I_m` the
/// velocity coordinates are still the second half.
pub fn vel_sel(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n / 2, n, |a, b| if b == n / 2 + a { 1.0 } else { 0.0 })
}

/// `Γ_k = [A  B_k  0  C_k Jᵀ]` (last block only if `nb = 4`): `ẋ(t) = Γ_k ξ`.
pub fn gamma(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, nb: usize) -> DMatrix<f64> {
    let n = a.nrows();
    let sizes = xi_sizes(n, nb);
    let mut g = DMatrix::zeros(n, sizes.iter().sum());
    g.view_mut((0, 0), (n, n)).copy_from(a);
    g.view_mut((0, n), (n, n)).copy_from(b);
    if nb == 4 {
        debug_assert!(c.columns(0, n / 2).amax() == 0.0, "C acts on velocities only");
        g.view_mut((0, 3 * n), (n, n / 2)).copy_from(&(c * vel_sel(n).transpose()));
    }
    g
}

impl<'a> Setup<'a> {
    /// Modes entering LMIs: `(system mode index, uses its own P, Markov row)`.
    fn lmi_modes(&self) -> Vec<usize> {
        match self.variant {
            Variant::Markov | Variant::Common => (0..self.sys.modes.len()).collect(),
            Variant::FixedUnion | Variant::FixedMode(_) => vec![0],
        }
    }

    /// Builds variables and constraints (docs §4, eqs. (Φ), (C1)–(C3)).
    pub fn layout(&self) -> Layout {
        let n = self.sys.dim();
        let bounded = matches!(self.rate, DelayRate::Bounded(_));
        let r = match self.rate {
            DelayRate::Bounded(r) => r,
            DelayRate::Unbounded => 1.0,
        };
        let neutral = self.sys.is_neutral();
        let nb = if neutral { 4 } else { 3 };
        let sizes = xi_sizes(n, nb);
        let dim: usize = sizes.iter().sum();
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
        let q2 = add("Q2".into(), Shape::Sym(n), true, &mut blocks);
        let s = (neutral && (bounded || self.neutral_constant))
            .then(|| add("S".into(), Shape::Sym(n / 2), true, &mut blocks));
        let rn = self.neutral_rate();
        let rv = add("R".into(), Shape::Sym(n), true, &mut blocks);
        let xv = add("X".into(), Shape::Full(n), false, &mut blocks);
        let t_index = off;

        let e: Vec<DMatrix<f64>> = (0..nb).map(|i| sel(i, &sizes)).collect();
        let eye = DMatrix::<f64>::identity(n, n);
        let h2 = self.h * self.h;
        let mut lmis = Vec::new();
        let mut modes = Vec::new();
        for (idx, &k) in lmi_modes.iter().enumerate() {
            let (b, c) = &self.sys.modes[k];
            let g = gamma(&self.sys.a, b, c, nb);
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
            // F = −Φ_k.
            let mut t = vec![Term { var: pk, l: e[0].clone(), m: g.clone(), c: -1.0 }];
            for &(pj, lam) in &markov {
                t.push(Term { var: pj, l: e[0].clone(), m: e[0].clone(), c: -0.5 * lam });
            }
            if let Some(q1) = q1 {
                t.push(Term { var: q1, l: e[0].clone(), m: e[0].clone(), c: -0.5 });
                t.push(Term { var: q1, l: e[1].clone(), m: e[1].clone(), c: 0.5 * (1.0 - r) });
            }
            t.push(Term { var: q2, l: e[0].clone(), m: e[0].clone(), c: -0.5 });
            t.push(Term { var: q2, l: e[2].clone(), m: e[2].clone(), c: 0.5 });
            if let Some(s) = s {
                let jg = &jv * &g;
                t.push(Term { var: s, l: jg.clone(), m: jg, c: -0.5 });
                t.push(Term { var: s, l: e[3].clone(), m: e[3].clone(), c: 0.5 * (1.0 - rn) });
            }
            t.push(Term { var: rv, l: g.clone(), m: g.clone(), c: -0.5 * h2 });
            let d1 = &e[0] - &e[1];
            let d2 = &e[1] - &e[2];
            t.push(Term { var: rv, l: d1.clone(), m: d1.clone(), c: 0.5 });
            t.push(Term { var: rv, l: d2.clone(), m: d2.clone(), c: 0.5 });
            t.push(Term { var: xv, l: d1, m: d2, c: 1.0 });
            lmis.push(Lmi { name: format!("Phi{}", k + 1), dim, terms: t });
            modes.push((k, pk, markov));
        }
        for &pk in &p {
            lmis.push(Lmi {
                name: blocks[pk].name.clone(),
                dim: n,
                terms: vec![Term { var: pk, l: eye.clone(), m: eye.clone(), c: 0.5 }],
            });
        }
        for v in [q1, Some(q2), s].into_iter().flatten() {
            let nv = blocks[v].shape.n();
            let ev = DMatrix::<f64>::identity(nv, nv);
            lmis.push(Lmi {
                name: blocks[v].name.clone(),
                dim: nv,
                terms: vec![Term { var: v, l: ev.clone(), m: ev, c: 0.5 }],
            });
        }
        // [R X; Xᵀ R] ⪰ t I  (reciprocally convex condition).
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
        });
        Layout { blocks, t_index, lmis, p, q1, q2, s, r: rv, x: xv, nb, modes }
    }
}

/// Decoded decision matrices.
#[derive(Clone, Debug)]
pub struct Decision {
    pub mats: Vec<DMatrix<f64>>,
    pub t: f64,
}

impl Decision {
    /// Reads the solver vector `x` back into matrices.
    pub fn from_x(layout: &Layout, x: &[f64]) -> Self {
        let mats = layout
            .blocks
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
            .collect();
        Decision { mats, t: x[layout.t_index] }
    }

    /// `Φ_k` of eq. (Φ) by direct matrix algebra (independent of [`Lmi::terms`]).
    pub fn phi(&self, setup: &Setup, layout: &Layout, lmi_mode: usize) -> DMatrix<f64> {
        let n = setup.sys.dim();
        let nb = layout.nb;
        let (k, pk, markov) = &layout.modes[lmi_mode];
        let (b, c) = &setup.sys.modes[*k];
        let a = &setup.sys.a;
        let r = match setup.rate {
            DelayRate::Bounded(r) => r,
            DelayRate::Unbounded => 1.0,
        };
        let z = DMatrix::<f64>::zeros(n, n);
        let sizes = xi_sizes(n, nb);
        let offs: Vec<usize> = (0..nb).map(|i| sizes[..i].iter().sum()).collect();
        let dim: usize = sizes.iter().sum();
        let jv = vel_sel(n);
        let p = &self.mats[*pk];
        let q2 = &self.mats[layout.q2];
        let rr = &self.mats[layout.r];
        let xx = &self.mats[layout.x];
        let q1 = layout.q1.map_or(z.clone(), |v| self.mats[v].clone());
        let s = layout.s.map_or(DMatrix::zeros(n / 2, n / 2), |v| self.mats[v].clone());
        let mut phi = DMatrix::zeros(dim, dim);
        let mut put = |i: usize, j: usize, m: &DMatrix<f64>| {
            let mut v = phi.view_mut((offs[i], offs[j]), (sizes[i], sizes[j]));
            v += m;
        };
        let lam_p = markov.iter().fold(z.clone(), |acc, &(pj, l)| acc + &self.mats[pj] * l);
        let h2 = setup.h * setup.h;
        let w = jv.transpose() * &s * &jv + rr * h2; // weight of ẋ(t): JᵀSJ + h²R
                                                     // He(e1ᵀPΓ): row-block 1 gets PΓ, column-block 1 gets (PΓ)ᵀ.
        let pa = p * a;
        let pb = p * b;
        put(0, 0, &(&pa + pa.transpose() + &lam_p + &q1 + q2 - rr));
        put(0, 1, &(&pb + rr - xx));
        put(1, 0, &(pb.transpose() + rr - xx.transpose()));
        put(0, 2, xx);
        put(2, 0, &xx.transpose());
        put(1, 1, &(-&q1 * (1.0 - r) - rr * 2.0 + xx + xx.transpose()));
        put(1, 2, &(rr - xx));
        put(2, 1, &(rr - xx.transpose()));
        put(2, 2, &(-q2 - rr));
        if nb == 4 {
            let pc = p * c * jv.transpose();
            put(0, 3, &pc);
            put(3, 0, &pc.transpose());
            put(3, 3, &(-&s * (1.0 - setup.neutral_rate())));
        }
        // Γᵀ W Γ.
        let g = gamma(a, b, c, nb);
        phi += g.transpose() * w * &g;
        phi
    }
}
