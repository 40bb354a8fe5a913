//! Clarabel's `PSDTriangleConeT(n)` packing (docs/certification.md §6).
//!
//! A symmetric `n×n` matrix `X` is stored as its upper triangle, column by
//! column, with off-diagonal entries scaled by `√2`:
//! `svec(X) = [X00, √2·X01, X11, √2·X02, √2·X12, X22, …]`.
//! With this scaling `⟨svec X, svec Y⟩ = tr(XY)`, which is why the cone uses it.

use nalgebra::DMatrix;

/// Length of the packed vector of an `n×n` symmetric matrix.
pub const fn tri_len(n: usize) -> usize {
    n * (n + 1) / 2
}

/// Position of entry `(i, j)`, `i ≤ j`, in the packed vector.
#[inline]
pub const fn tri_index(i: usize, j: usize) -> usize {
    debug_assert!(i <= j);
    j * (j + 1) / 2 + i
}

/// Scale applied to entry `(i, j)`: 1 on the diagonal, `√2` off it.
#[inline]
pub fn tri_weight(i: usize, j: usize) -> f64 {
    if i == j {
        1.0
    } else {
        std::f64::consts::SQRT_2
    }
}

/// Packs the upper triangle of `x` (assumed symmetric).
pub fn svec(x: &DMatrix<f64>) -> Vec<f64> {
    let n = x.nrows();
    let mut v = Vec::with_capacity(tri_len(n));
    for j in 0..n {
        for i in 0..=j {
            v.push(tri_weight(i, j) * x[(i, j)]);
        }
    }
    v
}

/// Inverse of [`svec`]. Returns `None` if `v.len()` is not a triangular number.
pub fn smat(v: &[f64]) -> Option<DMatrix<f64>> {
    let n = ((((8 * v.len() + 1) as f64).sqrt() - 1.0) / 2.0).round() as usize;
    if tri_len(n) != v.len() {
        return None;
    }
    let mut x = DMatrix::zeros(n, n);
    for j in 0..n {
        for i in 0..=j {
            let e = v[tri_index(i, j)] / tri_weight(i, j);
            x[(i, j)] = e;
            x[(j, i)] = e;
        }
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand example: the 3×3 matrix of Clarabel's `example_sdp.rs` layout.
    #[test]
    fn hand_example_3x3() {
        let x = DMatrix::from_row_slice(3, 3, &[1., 2., 4., 2., 3., 5., 4., 5., 6.]);
        let r2 = std::f64::consts::SQRT_2;
        let want = [1., 2. * r2, 3., 4. * r2, 5. * r2, 6.];
        let got = svec(&x);
        assert_eq!(got.len(), 6);
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-15);
        }
        assert_eq!(smat(&got).unwrap(), x);
        assert_eq!(tri_index(0, 2), 3);
        assert_eq!(tri_index(1, 2), 4);
        assert_eq!(tri_index(2, 2), 5);
    }

    #[test]
    fn inner_product_is_trace() {
        let a = DMatrix::from_fn(4, 4, |i, j| (1 + i + j) as f64 + 0.1 * (i * j) as f64);
        let b = DMatrix::from_fn(4, 4, |i, j| ((i as f64) - (j as f64)).powi(2) - 1.5);
        let ip: f64 = svec(&a).iter().zip(svec(&b)).map(|(x, y)| x * y).sum();
        assert!((ip - (&a * &b).trace()).abs() < 1e-12);
    }

    #[test]
    fn smat_rejects_bad_length() {
        assert!(smat(&[1.0, 2.0]).is_none());
        assert_eq!(smat(&[]).unwrap().nrows(), 0);
    }
}
