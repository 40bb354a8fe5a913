//! Assembly of the margin SDP and its solution by Clarabel (docs §6).
//!
//! ```text
//! maximise t  s.t.  F_i(x) − t·I ⪰ 0  (every Lmi of the layout),
//!                   Σ tr(P_k, Q1, Q2, S, R) = 1.
//! ```
//! Clarabel solves `min cᵀx` s.t. `b − A x ∈ K`; for a PSD row block
//! `s = svec(F(x) − tI)`, so the column of scalar `x_i` is `−svec(F(E_i))` and
//! the column of `t` is `svec(I)`.  `t` is free, so the problem is always
//! feasible and `t* > 0` ⇔ the strict LMIs are feasible (homogeneity).

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use serde::{Deserialize, Serialize};

use crate::functional::{Block, Layout, Lmi, Shape};
use crate::packing::{tri_index, tri_len, tri_weight};
use crate::problem::KktSolver;
use crate::{CertifyError, Options};

/// Clarabel's outcome, mirrored so callers need not depend on Clarabel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverStatus {
    Solved,
    AlmostSolved,
    PrimalInfeasible,
    DualInfeasible,
    AlmostPrimalInfeasible,
    AlmostDualInfeasible,
    MaxIterations,
    MaxTime,
    NumericalError,
    InsufficientProgress,
    Other,
    /// The solver was not run (a structural reason decided the verdict).
    NotRun,
}

impl From<clarabel::solver::SolverStatus> for SolverStatus {
    fn from(s: clarabel::solver::SolverStatus) -> Self {
        use clarabel::solver::SolverStatus as C;
        match s {
            C::Solved => SolverStatus::Solved,
            C::AlmostSolved => SolverStatus::AlmostSolved,
            C::PrimalInfeasible => SolverStatus::PrimalInfeasible,
            C::DualInfeasible => SolverStatus::DualInfeasible,
            C::AlmostPrimalInfeasible => SolverStatus::AlmostPrimalInfeasible,
            C::AlmostDualInfeasible => SolverStatus::AlmostDualInfeasible,
            C::MaxIterations => SolverStatus::MaxIterations,
            C::MaxTime => SolverStatus::MaxTime,
            C::NumericalError => SolverStatus::NumericalError,
            C::InsufficientProgress => SolverStatus::InsufficientProgress,
            _ => SolverStatus::Other,
        }
    }
}

impl std::fmt::Display for SolverStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self:?}")
    }
}

/// Problem data in Clarabel's form (also written out for the CVXPY bench).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConicData {
    pub n: usize,
    /// Triplets of `A` (row, col, value).
    pub a_rows: Vec<usize>,
    pub a_cols: Vec<usize>,
    pub a_vals: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    /// One zero-cone row first, then PSD cone sizes in order.
    pub zero_rows: usize,
    pub psd_dims: Vec<usize>,
}

/// Raw solver result.
#[derive(Clone, Debug)]
pub struct SolveResult {
    pub status: SolverStatus,
    pub x: Vec<f64>,
    pub iterations: u32,
    /// Clarabel's own solve time, s.
    pub solve_time: f64,
    /// Assembly + setup + solve, s.
    pub wall_time: f64,
}

/// Builds `A, b, c` and the cone list from the layout.
pub fn assemble(layout: &Layout) -> ConicData {
    let mut d = assemble_parts(&layout.blocks, &layout.lmis, layout.t_index);
    // Scalars tied by symmetry share a column (docs §6.1); duplicates are summed.
    d.a_cols = d.a_cols.iter().map(|&c| layout.cols[c]).collect();
    d.n = layout.n_scalars();
    d.c = vec![0.0; d.n];
    d.c[d.n - 1] = -1.0;
    d
}

#[allow(clippy::needless_range_loop)] // (row, column) indices are the maths here
/// Builds `A, b, c` for `max t` s.t. every `lmi ⪰ t I`, `Σ tr(in_trace blocks) = 1`;
/// `t` is scalar `t_index` (the last one).
pub fn assemble_parts(blocks: &[Block], lmis: &[Lmi], t_index: usize) -> ConicData {
    let nx = t_index + 1;
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    // Row 0: zero cone, s = 1 − Σ tr(blocks) = 0.
    for blk in blocks.iter().filter(|b| b.in_trace) {
        if let Shape::Sym(n) = blk.shape {
            for d in 0..n {
                ri.push(0);
                ci.push(blk.offset + tri_index(d, d));
                vi.push(1.0);
            }
        }
    }
    b.push(1.0);
    let mut row0 = 1;
    let mut psd_dims = Vec::with_capacity(lmis.len());
    for lmi in lmis {
        let dim = lmi.dim;
        for term in &lmi.terms {
            let blk = &blocks[term.var];
            let nv = blk.shape.n();
            // Nonzeros of the rows of L and M.
            let nz = |m: &nalgebra::DMatrix<f64>, a: usize| -> Vec<(usize, f64)> {
                (0..dim).filter(|&p| m[(a, p)] != 0.0).map(|p| (p, m[(a, p)])).collect()
            };
            let lrows: Vec<_> = (0..nv).map(|a| nz(&term.l, a)).collect();
            let mrows: Vec<_> = (0..nv).map(|a| nz(&term.m, a)).collect();
            // c·He(l_aᵀ m_b) accumulated into upper-triangle entries of F.
            let mut emit = |col: usize, la: &[(usize, f64)], mb: &[(usize, f64)]| {
                for &(p, u) in la {
                    for &(q, v) in mb {
                        let (i, j) = if p <= q { (p, q) } else { (q, p) };
                        let val = term.c * u * v * if p == q { 2.0 } else { 1.0 };
                        ri.push(row0 + tri_index(i, j));
                        ci.push(col);
                        vi.push(-tri_weight(i, j) * val);
                    }
                }
            };
            match blk.shape {
                Shape::Sym(n) => {
                    for bcol in 0..n {
                        for arow in 0..=bcol {
                            let col = blk.offset + tri_index(arow, bcol);
                            emit(col, &lrows[arow], &mrows[bcol]);
                            if arow != bcol {
                                emit(col, &lrows[bcol], &mrows[arow]);
                            }
                        }
                    }
                }
                Shape::Full(n) => {
                    for bcol in 0..n {
                        for arow in 0..n {
                            emit(blk.offset + bcol * n + arow, &lrows[arow], &mrows[bcol]);
                        }
                    }
                }
            }
        }
        // −t·I: column of t is +svec(I).
        for d in 0..dim {
            ri.push(row0 + tri_index(d, d));
            ci.push(t_index);
            vi.push(1.0);
        }
        b.extend(std::iter::repeat(0.0).take(tri_len(dim)));
        row0 += tri_len(dim);
        psd_dims.push(dim);
    }
    let mut c = vec![0.0; nx];
    c[t_index] = -1.0;
    ConicData { n: nx, a_rows: ri, a_cols: ci, a_vals: vi, b, c, zero_rows: 1, psd_dims }
}

extern "C" {
    /// OpenBLAS (linked through `openblas-src`, feature `system`).
    fn openblas_set_num_threads(n: std::ffi::c_int);
}

/// OpenBLAS on one thread. Clarabel's BLAS calls are on the PSD cones' small dense
/// blocks (20×20 or 28×28): OpenBLAS' own threads only add spin-waiting, which on a
/// loaded 2-core machine made single solves up to 10× slower (docs §11). Parallelism
/// comes from running several solves at once (`sweep`) and from faer's KKT threads.
fn single_threaded_blas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: a plain setter of OpenBLAS' global thread count, called once, before any
    // BLAS call of this process.
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// Solves the conic problem with Clarabel.
pub fn solve(data: &ConicData, cfg: &Options) -> Result<SolveResult, CertifyError> {
    let t0 = Instant::now();
    single_threaded_blas();
    let m = data.b.len();
    let a = CscMatrix::new_from_triplets(m, data.n, data.a_rows.clone(), data.a_cols.clone(), data.a_vals.clone());
    let p = CscMatrix::zeros((data.n, data.n));
    let mut cones = vec![SupportedConeT::ZeroConeT(data.zero_rows)];
    cones.extend(data.psd_dims.iter().map(|&d| SupportedConeT::PSDTriangleConeT(d)));
    let settings = DefaultSettings {
        verbose: cfg.verbose,
        max_iter: cfg.max_iter,
        chordal_decomposition_enable: cfg.chordal,
        direct_solve_method: match cfg.kkt {
            KktSolver::Faer => "faer".into(),
            KktSolver::Qdldl => "qdldl".into(),
        },
        max_threads: cfg.solver_threads,
        tol_gap_abs: cfg.tol,
        tol_gap_rel: cfg.tol,
        tol_feas: cfg.tol,
        // Lean profile (docs §11): on these SDPs (Σ tr = 1, gains and weights of order
        // 0.01–1) Ruiz equilibration only costs iterations (22 with, 18 without on the
        // paper set) and iterative refinement only KKT products; `certify` retries an
        // unfinished lean solve with Clarabel's defaults.
        equilibrate_enable: !cfg.lean_solver,
        iterative_refinement_enable: !cfg.lean_solver,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &data.c, &a, &data.b, &cones, settings)
        .map_err(|e| CertifyError::Solver(format!("{e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    Ok(SolveResult {
        status: sol.status.into(),
        x: sol.x.clone(),
        iterations: sol.iterations,
        solve_time: sol.solve_time,
        wall_time: t0.elapsed().as_secs_f64(),
    })
}
