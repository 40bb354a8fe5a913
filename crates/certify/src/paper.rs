//! Theorem 1 of the paper, eq. (29), exactly as printed (docs §2).
//!
//! ```text
//! ⎡ ψ11  ψ12                 0                  PC + 2h AᵀRC ⎤
//! ⎢  *   2h BᵀRB − 2h⁻¹R     h⁻¹R               2h BᵀRC      ⎥  < 0
//! ⎢  *    *                 (r−1)Q − h⁻¹R       0            ⎥
//! ⎣  *    *                  *                  2h CᵀRC      ⎦
//! ψ11 = AᵀP + PA + Q + 2h AᵀRA − h⁻¹R,  ψ12 = PB + h⁻¹R + 2h AᵀRB
//! ```
//! The (4,4) block `2h CᵀRC` is `⪰ 0` for `R ⪰ 0`, and `C` has zero rows, so
//! for any `w` with `Cw = 0` the vector `v = [0; 0; 0; w]` gives `vᵀ M v = 0`
//! whatever `P, Q, R` are: eq. (29) can never be negative definite.

use nalgebra::{DMatrix, DVector};

use crate::functional::{Block, Lmi, Shape, Term};

/// The matrix of eq. (29) (blocks ordered `E(t), E(t−τ1), E(t−τ2), Ė(t−τ1)`).
#[allow(clippy::too_many_arguments)]
pub fn paper_lmi(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    p: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r_mat: &DMatrix<f64>,
    h: f64,
    r: f64,
) -> DMatrix<f64> {
    let n = a.nrows();
    let hi = 1.0 / h;
    let at = a.transpose();
    let psi11 = &at * p + p * a + q + (&at * r_mat * a) * (2.0 * h) - r_mat * hi;
    let psi12 = p * b + r_mat * hi + (&at * r_mat * b) * (2.0 * h);
    let m14 = p * c + (&at * r_mat * c) * (2.0 * h);
    let m22 = (b.transpose() * r_mat * b) * (2.0 * h) - r_mat * (2.0 * hi);
    let m23 = r_mat * hi;
    let m24 = (b.transpose() * r_mat * c) * (2.0 * h);
    let m33 = q * (r - 1.0) - r_mat * hi;
    let m44 = (c.transpose() * r_mat * c) * (2.0 * h);
    let z = DMatrix::<f64>::zeros(n, n);
    let rows = [[&psi11, &psi12, &z, &m14], [&z, &m22, &m23, &m24], [&z, &z, &m33, &z], [&z, &z, &z, &m44]];
    let mut m = DMatrix::zeros(4 * n, 4 * n);
    for (i, row) in rows.iter().enumerate() {
        for (j, blk) in row.iter().enumerate() {
            if j >= i {
                m.view_mut((i * n, j * n), (n, n)).copy_from(blk);
                if j > i {
                    m.view_mut((j * n, i * n), (n, n)).copy_from(&blk.transpose());
                }
            }
        }
    }
    m
}

/// A vector `v = [0; 0; 0; w]`, `Cw = 0`, `|w| = 1`, with `vᵀ M v = 0` for the
/// matrix of eq. (29) and any `P, Q, R` (`C` always has a kernel: its first
/// `N` rows and columns are zero).
pub fn null_witness(c: &DMatrix<f64>) -> DVector<f64> {
    let n = c.nrows();
    let mut v = DVector::zeros(4 * n);
    // e_0 (a position coordinate) is in ker C since C = [0 0; 0 −γL1].
    let col0_zero = (0..n).all(|i| c[(i, 0)] == 0.0);
    assert!(col0_zero, "C must have a zero first column (eq. (28))");
    v[3 * n] = 1.0;
    v
}

/// Margin SDP for eq. (29) itself: `max t` s.t. `−M(P,Q,R) ⪰ tI`, `P, Q, R ⪰ tI`,
/// `tr P + tr Q + tr R = 1`. The optimum is `t* ≤ 0` (docs §2); returned for the
/// demonstration in tests and the `lmi-tool paper` command.
pub fn paper_margin_sdp(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    h: f64,
    r: f64,
) -> (Vec<Block>, Vec<Lmi>, usize) {
    let n = a.nrows();
    let sq = Shape::Sym(n);
    let blocks = vec![
        Block { name: "P".into(), shape: sq, offset: 0, in_trace: true },
        Block { name: "Q".into(), shape: sq, offset: sq.scalars(), in_trace: true },
        Block { name: "R".into(), shape: sq, offset: 2 * sq.scalars(), in_trace: true },
    ];
    let t_index = 3 * sq.scalars();
    let sel = |i: usize| DMatrix::from_fn(n, 4 * n, |x, y| if y == i * n + x { 1.0 } else { 0.0 });
    let e: Vec<_> = (0..4).map(sel).collect();
    // Γ = [A B 0 C] (ẋ(t) = Γ ξ); eq. (29) = He(e1ᵀPΓ) + e1ᵀQe1 + (r−1)e3ᵀQe3 + 2h ΓᵀRΓ
    //   − h⁻¹ (e1−e2)ᵀR(e1−e2) − h⁻¹ (e2−e3)ᵀR(e2−e3).
    let mut g = DMatrix::zeros(n, 4 * n);
    g.view_mut((0, 0), (n, n)).copy_from(a);
    g.view_mut((0, n), (n, n)).copy_from(b);
    g.view_mut((0, 3 * n), (n, n)).copy_from(c);
    let d1 = &e[0] - &e[1];
    let d2 = &e[1] - &e[2];
    let hi = 1.0 / h;
    let terms = vec![
        Term { var: 0, l: e[0].clone(), m: g.clone(), c: -1.0 },
        Term { var: 1, l: e[0].clone(), m: e[0].clone(), c: -0.5 },
        Term { var: 1, l: e[2].clone(), m: e[2].clone(), c: -0.5 * (r - 1.0) },
        Term { var: 2, l: g.clone(), m: g, c: -h },
        Term { var: 2, l: d1.clone(), m: d1, c: 0.5 * hi },
        Term { var: 2, l: d2.clone(), m: d2, c: 0.5 * hi },
    ];
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lmis = vec![Lmi { name: "-(29)".into(), dim: 4 * n, terms, mode: None }];
    for (v, name) in ["P", "Q", "R"].iter().enumerate() {
        lmis.push(Lmi {
            name: (*name).into(),
            dim: n,
            terms: vec![Term { var: v, l: eye.clone(), m: eye.clone(), c: 0.5 }],
            mode: None,
        });
    }
    (blocks, lmis, t_index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{sets, Gains};
    use crate::system::{a_matrix, bc_matrices};

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        // Deterministic pseudo-random symmetric positive definite matrix.
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let g = DMatrix::from_fn(n, n, |_, _| next());
        &g * g.transpose() + DMatrix::identity(n, n) * 0.1
    }

    /// The (4,4) block is 2h CᵀRC ⪰ 0 and the witness gives vᵀMv = 0: never < 0.
    #[test]
    fn eq29_can_never_be_negative_definite() {
        let union = crate::problem::union_mode(&sets::tdma());
        let a = a_matrix(4, 1);
        let (b, c) = bc_matrices(&union, Gains::PAPER, 1);
        let n = a.nrows();
        for seed in 1..20 {
            let (p, q, r) = (spd(n, seed), spd(n, seed + 100), spd(n, seed + 200));
            let m = paper_lmi(&a, &b, &c, &p, &q, &r, 0.8, 0.8);
            assert!((&m - m.transpose()).amax() < 1e-12);
            let m44 = m.view((3 * n, 3 * n), (n, n)).clone_owned();
            assert!((&m44 - (c.transpose() * &r * &c) * 1.6).amax() < 1e-12);
            let e44 = nalgebra::SymmetricEigen::new(m44).eigenvalues;
            assert!(e44.min() > -1e-12, "2h CᵀRC must be ⪰ 0");
            let v = null_witness(&c);
            let quad = (v.transpose() * &m * &v)[(0, 0)];
            assert!(quad.abs() < 1e-12);
            let emax = nalgebra::SymmetricEigen::new(m).eigenvalues.max();
            assert!(emax >= -1e-12, "λ_max = {emax} would mean M < 0");
        }
    }

    /// Even the solver finds no strictly feasible point: t* ≤ 0 (up to tolerance).
    #[test]
    fn eq29_margin_sdp_is_nonpositive() {
        let md = crate::problem::mode_from_edges(2, &[(0, 1), (1, 2)]);
        let a = a_matrix(2, 1);
        let (b, c) = bc_matrices(&md, Gains::PAPER, 1);
        let (blocks, lmis, t) = paper_margin_sdp(&a, &b, &c, 0.8, 0.8);
        let data = crate::sdp::assemble_parts(&blocks, &lmis, t);
        let res = crate::sdp::solve(&data, &crate::Options::default()).unwrap();
        let tstar = res.x[t];
        assert!(tstar <= 1e-7, "t* = {tstar}, status {:?}", res.status);
    }
}
