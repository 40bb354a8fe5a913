//! Graph maths shared by the scenario (links) and the certificate (Laplacians): the
//! uniform transition-rate matrix Λ, the checks a generator Λ must pass, and who hears
//! the leader (the spanning tree rooted at vehicle 0). Written once, here; `certify`
//! uses them.

use nalgebra::DMatrix;

/// Λ with the same rate between any two of n modes: Λᵢⱼ = rate (i ≠ j), Λᵢᵢ = −(n−1)·rate.
pub fn uniform_rates(n: usize, rate: f64) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| if i == j { -(n as f64 - 1.0) * rate } else { rate })
}

/// Why a matrix is not the generator of a continuous-time Markov chain.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RatesError {
    #[error("Λ is {rows}×{cols}; it must be square, one row and column per mode")]
    NotSquare { rows: usize, cols: usize },
    #[error("Λ[{row}][{col}] is {value}; rates must be finite")]
    NotFinite { row: usize, col: usize, value: f64 },
    #[error("Λ[{from}][{to}] is {value}; off-diagonal rates must be ≥ 0")]
    Negative { from: usize, to: usize, value: f64 },
    #[error("row {row} of Λ sums to {sum}; each row must sum to 0 (diagonal = −sum of the others)")]
    RowSum { row: usize, sum: f64 },
}

/// Relative tolerance of a row sum: |Σⱼ Λᵢⱼ| ≤ `ROW_SUM_TOLERANCE` · max(Σⱼ |Λᵢⱼ|, 1).
pub const ROW_SUM_TOLERANCE: f64 = 1e-9;

/// Checks that Λ is a generator: square, finite, Λᵢⱼ ≥ 0 for i ≠ j, every row summing to
/// 0 within [`ROW_SUM_TOLERANCE`]. Row by row, the first fault found is the one named.
pub fn check_rates(rates: &DMatrix<f64>) -> Result<(), RatesError> {
    let (rows, cols) = rates.shape();
    if rows != cols {
        return Err(RatesError::NotSquare { rows, cols });
    }
    for i in 0..rows {
        for j in 0..cols {
            let value = rates[(i, j)];
            if !value.is_finite() {
                return Err(RatesError::NotFinite { row: i, col: j, value });
            }
            if i != j && value < 0.0 {
                return Err(RatesError::Negative { from: i, to: j, value });
            }
        }
        let sum: f64 = rates.row(i).sum();
        if sum.abs() > ROW_SUM_TOLERANCE * rates.row(i).abs().sum().max(1.0) {
            return Err(RatesError::RowSum { row: i, sum });
        }
    }
    Ok(())
}

/// Which of vehicles 0..=followers hear the leader (vehicle 0) through a directed path
/// of `links` (`(from, to)`: `to` hears `from`); index 0, the leader, is `true`. The
/// graph has a spanning tree rooted at the leader iff every entry is `true`. Links that
/// name a vehicle beyond `followers` are ignored.
pub fn reached_from_leader(followers: usize, links: impl IntoIterator<Item = (usize, usize)>) -> Vec<bool> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); followers + 1];
    for (from, to) in links {
        if from <= followers && to <= followers {
            out[from].push(to);
        }
    }
    let mut reached = vec![false; followers + 1];
    reached[0] = true;
    let mut frontier = vec![0usize];
    while let Some(v) = frontier.pop() {
        for &to in &out[v] {
            if !reached[to] {
                reached[to] = true;
                frontier.push(to);
            }
        }
    }
    reached
}

/// `true` iff every one of vehicles 0..=followers hears the leader through `links`.
pub fn has_spanning_tree(followers: usize, links: impl IntoIterator<Item = (usize, usize)>) -> bool {
    reached_from_leader(followers, links).iter().all(|&r| r)
}

/// The links of a mode given as Laplacians over followers 1..=N (index i is follower
/// i + 1): (L₂)ᵢᵢ = c_i0 > 0 is the link 0 → i + 1, (L₁)ᵢⱼ = −aᵢⱼ < 0 (i ≠ j) the link
/// j + 1 → i + 1 (receiver i hears sender j).
pub fn links_of_laplacians<'a>(
    l1: &'a DMatrix<f64>,
    l2: &'a DMatrix<f64>,
) -> impl Iterator<Item = (usize, usize)> + 'a {
    let n = l1.nrows();
    let pinned = (0..n).filter(move |&i| l2[(i, i)] > 0.0).map(|i| (0, i + 1));
    let between = (0..n)
        .flat_map(move |i| (0..n).map(move |j| (i, j)))
        .filter(move |&(i, j)| i != j && l1[(i, j)] < 0.0)
        .map(|(i, j)| (j + 1, i + 1));
    pinned.chain(between)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_rates_by_hand() {
        // Three modes at 0.5 /s: leave each at 2 × 0.5 = 1 /s.
        #[rustfmt::skip]
        let by_hand = DMatrix::from_row_slice(3, 3, &[
            -1.0,  0.5,  0.5,
             0.5, -1.0,  0.5,
             0.5,  0.5, -1.0,
        ]);
        assert_eq!(uniform_rates(3, 0.5), by_hand);
        assert_eq!(uniform_rates(1, 7.0), DMatrix::from_element(1, 1, 0.0), "one mode never leaves");
        assert!(check_rates(&uniform_rates(4, 0.5)).is_ok());
    }

    #[test]
    fn check_rates_names_the_first_fault() {
        let m = |rows: &[f64], n: usize| DMatrix::from_row_slice(n, rows.len() / n, rows);
        assert_eq!(check_rates(&m(&[0.0, 0.0], 1)), Err(RatesError::NotSquare { rows: 1, cols: 2 }));
        assert_eq!(
            check_rates(&m(&[-1.0, 1.0, 2.0, -1.0], 2)),
            Err(RatesError::RowSum { row: 1, sum: 1.0 }),
            "row 1: 2 − 1 = 1"
        );
        assert_eq!(
            check_rates(&m(&[1.0, -1.0, 0.0, 0.0], 2)),
            Err(RatesError::Negative { from: 0, to: 1, value: -1.0 })
        );
        let nan = check_rates(&m(&[0.0, f64::NAN, 0.0, 0.0], 2)).unwrap_err();
        assert!(matches!(nan, RatesError::NotFinite { row: 0, col: 1, .. }));
        // The tolerance is relative to the row: 1e6 rates may miss 0 by 1e-4, not 1e-2.
        assert!(check_rates(&m(&[-1e6, 1e6 + 1e-4, 0.0, 0.0], 2)).is_ok());
        assert!(check_rates(&m(&[-1e6, 1e6 + 1e-2, 0.0, 0.0], 2)).is_err());
    }

    #[test]
    fn who_hears_the_leader_on_small_graphs() {
        // 0→1→2, 3→4 (3 and 4 cut off), 4→3 a cycle without the leader.
        assert_eq!(reached_from_leader(4, [(0, 1), (1, 2), (3, 4), (4, 3)]), [true, true, true, false, false]);
        assert!(!has_spanning_tree(4, [(0, 1), (1, 2), (3, 4), (4, 3)]));
        // The paper's union G: 0→1, 1→2, 0→4, 4→3.
        assert!(has_spanning_tree(4, [(0, 1), (1, 2), (0, 4), (4, 3)]));
        // Direction matters: 1→0 does not let 1 hear the leader.
        assert_eq!(reached_from_leader(1, [(1, 0)]), [true, false]);
        assert!(has_spanning_tree(0, []), "a leader alone");
        assert_eq!(reached_from_leader(1, [(0, 9)]), [true, false], "out-of-range links ignored");
    }

    #[test]
    fn laplacian_links_by_hand() {
        // Followers 1, 2: 0 → 1 (c₁₀ = 2), 1 → 2 (a₂₁ = 1): row 1 of L₁ is (−1, 1).
        let l1 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, -1.0, 1.0]);
        let l2 = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.0]);
        assert_eq!(links_of_laplacians(&l1, &l2).collect::<Vec<_>>(), [(0, 1), (1, 2)]);
        assert!(has_spanning_tree(2, links_of_laplacians(&l1, &l2)));
        assert!(!has_spanning_tree(2, links_of_laplacians(&l1, &DMatrix::zeros(2, 2))));
    }
}
