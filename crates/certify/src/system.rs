//! The error system eq. (28): `Ė = A E + B_k E(t−τ) + C_k Ė(t−τ)`.
//!
//! `A = [0 I; 0 0]`, `B_k = [0 0; −α H_k  −β H_k]` with `H_k = L1k + L2k`,
//! `C_k = [0 0; 0 −γ L1k]`, all `⊗ I_channels`. The paper uses `⊗ I_5`; the five
//! output channels decouple, so `channels = 1` loses nothing (docs §3).

use nalgebra::DMatrix;

use crate::problem::{Gains, TopologyMode};

/// `M ⊗ I_m`.
pub fn kron_eye(mat: &DMatrix<f64>, m: usize) -> DMatrix<f64> {
    if m == 1 {
        return mat.clone();
    }
    let (r, c) = mat.shape();
    DMatrix::from_fn(r * m, c * m, |i, j| if i % m == j % m { mat[(i / m, j / m)] } else { 0.0 })
}

/// `A = [0 I; 0 0] ⊗ I_m` (state ordered positions then velocities).
pub fn a_matrix(n_followers: usize, m: usize) -> DMatrix<f64> {
    let n = n_followers;
    let a = DMatrix::from_fn(2 * n, 2 * n, |i, j| if i < n && j == i + n { 1.0 } else { 0.0 });
    kron_eye(&a, m)
}

/// `(B_k, C_k)` of eq. (28) for one topology mode.
pub fn bc_matrices(mode: &TopologyMode, g: Gains, m: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = mode.l1.nrows();
    let h = &mode.l1 + &mode.l2;
    let mut b = DMatrix::zeros(2 * n, 2 * n);
    let mut c = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        for j in 0..n {
            b[(n + i, j)] = -g.alpha * h[(i, j)];
            b[(n + i, n + j)] = -g.beta * h[(i, j)];
            c[(n + i, n + j)] = -g.gamma * mode.l1[(i, j)];
        }
    }
    (kron_eye(&b, m), kron_eye(&c, m))
}

/// The error system of one problem, ready for the functional.
#[derive(Clone, Debug)]
pub struct ErrorSystem {
    pub a: DMatrix<f64>,
    /// `(B_k, C_k)` per mode.
    pub modes: Vec<(DMatrix<f64>, DMatrix<f64>)>,
}

impl ErrorSystem {
    pub fn new(modes: &[TopologyMode], g: Gains, channels: usize) -> Self {
        let n = modes[0].l1.nrows();
        ErrorSystem { a: a_matrix(n, channels), modes: modes.iter().map(|md| bc_matrices(md, g, channels)).collect() }
    }
    /// State dimension `2N·channels`.
    pub fn dim(&self) -> usize {
        self.a.nrows()
    }
    /// Whether any mode has a neutral term (`C_k ≠ 0`).
    pub fn is_neutral(&self) -> bool {
        self.modes.iter().any(|(_, c)| c.amax() > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::mode_from_edges;

    #[test]
    fn kron_layout() {
        let m = DMatrix::from_row_slice(2, 2, &[1., 2., 3., 4.]);
        let k = kron_eye(&m, 2);
        assert_eq!(k[(0, 2)], 2.0);
        assert_eq!(k[(1, 3)], 2.0);
        assert_eq!(k[(0, 3)], 0.0);
        assert_eq!(k[(3, 1)], 3.0);
    }

    #[test]
    fn single_follower_matrices() {
        let md = mode_from_edges(1, &[(0, 1)]);
        let (b, c) = bc_matrices(&md, Gains { alpha: 2.0, beta: 3.0, gamma: 5.0 }, 1);
        assert_eq!(b, DMatrix::from_row_slice(2, 2, &[0., 0., -2., -3.]));
        assert_eq!(c, DMatrix::zeros(2, 2)); // L1 = 0 for a single follower
        assert_eq!(a_matrix(1, 1), DMatrix::from_row_slice(2, 2, &[0., 1., 0., 0.]));
    }
}
