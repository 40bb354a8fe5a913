//! The cascade certificate (docs/certification.md §14): the full LMI's cost without its
//! growth, for formations whose links form a tree, a chain or any graph whose cycles are
//! small.
//!
//! Order the followers by the strongly connected blocks of the union graph, senders
//! before receivers. Every mode's `L1k`, `L2k` — and so `B_k`, `C_k` of (28) — are then
//! block lower triangular: a block hears only from itself and from earlier blocks. Give
//! block `b` the level `ℓ(b)` = length of the longest chain of blocks above it, and
//! change coordinates to `x̃ = T x`, `T = diag(s^ℓ(i))` (the same factor on a follower's
//! position and velocity, `0 < s ≤ 1`). `T` is constant and invertible, so `x̃` is stable
//! iff `x` is; in `x̃` every link from block `a` to block `b` is multiplied by
//! `s^(ℓ(b)−ℓ(a)) ≤ s`, while the blocks themselves are unchanged.
//!
//! Each block gets the full LMI of §4 for its own diagonal part (`L1k`, `L2k` restricted
//! to it: its in-degree from other blocks stays on its diagonal), small and solved once
//! per distinct block. Their decision matrices, placed block-diagonally, are a candidate
//! for the whole formation's LMI in `x̃`: as `s → 0` its `Φ_k` tends to the block-diagonal
//! matrix of the blocks' `Φ_k`, all negative definite, so some `s > 0` works. The tool
//! tries `s = 10⁻¹ … 10⁻⁶` and **checks the assembled matrices with the independent
//! eigenvalue check of the full LMI** ([`crate::check`]) — the verdict is the full LMI's,
//! in scaled coordinates; nothing about the decomposition is trusted.

use std::collections::HashMap;
use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::check;
use crate::functional::{Decision, Layout, Setup, Shape};
use crate::problem::{union_mode, MAX_FULL_FOLLOWERS};
use crate::system::ErrorSystem;
use crate::{
    solve_system, Certificate, CertifyError, CertifyProblem, Method, Options, Reason, RunVerdict, Solution,
    SolverStatus, TopologyMode, Variant,
};

/// The scalings tried for the assembled certificate, in order: any `0 < s ≤ 1` is a
/// valid change of coordinates, and `10⁻⁴` passed first on every formation measured
/// (each try is one dense check of the whole formation).
pub const SCALINGS: [f64; 4] = [1e-4, 1e-6, 1e-2, 1e-1];

/// The followers grouped into strongly connected blocks of the union graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decomposition {
    /// Follower indices (0-based) of each block, ascending; blocks in topological
    /// order (every link between blocks goes from an earlier to a later block).
    pub blocks: Vec<Vec<usize>>,
    /// Level of each block: 0 without links from other blocks, else one more than the
    /// highest level it hears from.
    pub level: Vec<usize>,
}

impl Decomposition {
    /// Level of every follower.
    pub fn follower_levels(&self, n: usize) -> Vec<usize> {
        let mut lev = vec![0; n];
        for (b, members) in self.blocks.iter().enumerate() {
            for &i in members {
                lev[i] = self.level[b];
            }
        }
        lev
    }

    pub fn largest_block(&self) -> usize {
        self.blocks.iter().map(Vec::len).max().unwrap_or(0)
    }
}

/// Strongly connected blocks of the union of `modes` (follower `j` → `i` when some
/// `l1[i][j] ≠ 0`), by Tarjan's algorithm without recursion (a 1024-chain must not
/// overflow the stack).
pub fn decompose(modes: &[TopologyMode]) -> Decomposition {
    let n = modes.first().map_or(0, |m| m.l1.nrows());
    // Out-neighbours: j → i.
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    for i in 0..n {
        for j in 0..n {
            if i != j && modes.iter().any(|m| m.l1[(i, j)] != 0.0) {
                out[j].push(i);
            }
        }
    }
    const NONE: usize = usize::MAX;
    let (mut index, mut low, mut on_stack) = (vec![NONE; n], vec![0; n], vec![false; n]);
    let (mut stack, mut sccs, mut counter) = (Vec::new(), Vec::<Vec<usize>>::new(), 0);
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        // (node, next out-neighbour position)
        let mut work = vec![(root, 0usize)];
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut pos)) = work.last_mut() {
            if *pos < out[v].len() {
                let w = out[v][*pos];
                *pos += 1;
                if index[w] == NONE {
                    index[w] = counter;
                    low[w] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                work.pop();
                if let Some(&(u, _)) = work.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut block = Vec::new();
                    loop {
                        let w = stack.pop().expect("v is on the stack");
                        on_stack[w] = false;
                        block.push(w);
                        if w == v {
                            break;
                        }
                    }
                    block.sort_unstable();
                    sccs.push(block);
                }
            }
        }
    }
    // Tarjan emits a block after every block reachable from it: reverse = senders first.
    sccs.reverse();
    let mut block_of = vec![0; n];
    for (b, members) in sccs.iter().enumerate() {
        for &i in members {
            block_of[i] = b;
        }
    }
    let mut level = vec![0; sccs.len()];
    for b in 0..sccs.len() {
        for &j in &sccs[b] {
            for &i in &out[j] {
                let c = block_of[i];
                if c != b {
                    debug_assert!(c > b, "topological order");
                    level[c] = level[c].max(level[b] + 1);
                }
            }
        }
    }
    Decomposition { blocks: sccs, level }
}

/// `L1k`, `L2k` restricted to one block (rows and columns of its followers). The
/// diagonal keeps the in-degree from other blocks, so this is the block's diagonal part
/// of (28), not a Laplacian of the subgraph.
pub fn restrict(mode: &TopologyMode, members: &[usize]) -> TopologyMode {
    let m = members.len();
    let pick = |a: &DMatrix<f64>| DMatrix::from_fn(m, m, |i, j| a[(members[i], members[j])]);
    TopologyMode { l1: pick(&mode.l1), l2: pick(&mode.l2) }
}

/// What the cascade did, reported with the certificate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CascadeSummary {
    /// Number of strongly connected blocks.
    pub blocks: usize,
    /// Followers in the largest block.
    pub largest_block: usize,
    /// Distinct block problems solved (equal blocks are solved once).
    pub distinct: usize,
    /// Longest chain of blocks (the highest level + 1).
    pub depth: usize,
    /// The scaling `s` whose assembled matrices passed the check (`None` if none did or
    /// a block was not certified).
    pub scaling: Option<f64>,
    /// The followers (1-based) of the first block that was not certified.
    pub failed_block: Option<Vec<usize>>,
}

/// What the block solves add up to, for the cascade's [`Certificate`].
#[derive(Default)]
struct Totals {
    iterations: u32,
    solve_time: f64,
    neutral_radius: f64,
    scalars: usize,
    lmi_dim: usize,
    symmetry: usize,
}

impl Totals {
    fn add(&mut self, c: &Certificate) {
        self.iterations += c.iterations;
        self.solve_time += c.solve_time;
        self.neutral_radius = self.neutral_radius.max(c.neutral_radius);
        self.scalars += c.size.0;
        self.lmi_dim = self.lmi_dim.max(c.size.1);
        self.symmetry = self.symmetry.max(c.symmetry);
    }

    #[allow(clippy::too_many_arguments)]
    fn certificate(
        &self,
        problem: &CertifyProblem,
        opts: &Options,
        t0: Instant,
        verdict: RunVerdict,
        status: SolverStatus,
        check: Option<check::CheckReport>,
        margin: f64,
    ) -> Certificate {
        Certificate {
            verdict,
            variant: opts.variant,
            h_d: problem.h_d,
            r: problem.r,
            gains: problem.gains,
            margin,
            status,
            iterations: self.iterations,
            solve_time: self.solve_time,
            wall_time: t0.elapsed().as_secs_f64(),
            check,
            neutral_radius: self.neutral_radius,
            size: (self.scalars, self.lmi_dim),
            form: opts.form,
            symmetry: self.symmetry,
            acceleration_constant_delay: opts.neutral_constant_delay,
            method: Method::Cascade,
            cascade: None,
        }
    }
}

/// The modes the variant's condition is stated on.
pub(crate) fn variant_modes(p: &CertifyProblem, variant: Variant) -> Result<Vec<TopologyMode>, CertifyError> {
    Ok(match variant {
        Variant::Markov | Variant::Common => p.modes.clone(),
        Variant::FixedUnion => vec![union_mode(&p.modes)],
        Variant::FixedMode(k) => vec![p.modes.get(k).cloned().ok_or(CertifyError::NoSuchMode(k))?],
    })
}

/// The error system (28) of `modes` in the scaled coordinates `x̃ = T x` of the module
/// docs; `None` if some mode has a link against the block order (then the decomposition
/// is wrong and nothing may be certified) or one that `s` would scale out of the normal
/// floating-point range (links that skip hundreds of levels).
pub(crate) fn scaled_system(
    modes: &[TopologyMode],
    gains: crate::Gains,
    levels: &[usize],
    s: f64,
) -> Option<ErrorSystem> {
    let mut sys = ErrorSystem::new(modes, gains, 1);
    let n = levels.len();
    for (b, c) in &mut sys.modes {
        for m in [b, c] {
            for i in 0..2 * n {
                for j in 0..2 * n {
                    let v = m[(i, j)];
                    if v == 0.0 {
                        continue;
                    }
                    let (li, lj) = (levels[i % n], levels[j % n]);
                    if li < lj {
                        return None;
                    }
                    let scaled = v * s.powi((li - lj) as i32);
                    // A link scaled below the normal range would be checked as (nearly)
                    // absent: refuse this s rather than check another system.
                    if !(scaled.abs() >= f64::MIN_POSITIVE) {
                        return None;
                    }
                    m[(i, j)] = scaled;
                }
            }
        }
    }
    Some(sys)
}

/// Whether the formation's error system has a neutral term (some `γ L1k ≠ 0`).
fn is_neutral(modes: &[TopologyMode], gamma: f64) -> bool {
    gamma != 0.0 && modes.iter().any(|m| m.l1.amax() > 0.0)
}

fn key(modes: &[TopologyMode]) -> Vec<u64> {
    let mut k = vec![modes[0].l1.nrows() as u64];
    for m in modes {
        k.extend(m.l1.iter().chain(m.l2.iter()).map(|v| v.to_bits()));
    }
    k
}

fn one_based(members: &[usize]) -> Vec<usize> {
    members.iter().map(|i| i + 1).collect()
}

/// Places the blocks' decision matrices block-diagonally into the formation's layout.
fn assemble(
    layout: &Layout,
    n: usize,
    decomposition: &Decomposition,
    solved: &[&(Layout, Decision)],
) -> Result<Decision, String> {
    let mut mats = Vec::with_capacity(layout.blocks.len());
    for blk in &layout.blocks {
        let dim = blk.shape.n();
        let mut m = DMatrix::zeros(dim, dim);
        for (members, (sub_layout, sub)) in decomposition.blocks.iter().zip(solved) {
            let idx = sub_layout
                .blocks
                .iter()
                .position(|b| b.name == blk.name)
                .ok_or_else(|| format!("block problem has no {}", blk.name))?;
            let sm = &sub.mats[idx];
            let k = members.len();
            // Index of local coordinate a in the formation's: positions then velocities
            // (2N-sized blocks), or velocities only (S, N-sized).
            let global = |a: usize| {
                if dim == 2 * n {
                    if a < k {
                        members[a]
                    } else {
                        n + members[a - k]
                    }
                } else {
                    members[a]
                }
            };
            if sm.nrows() != if dim == 2 * n { 2 * k } else { k } {
                return Err(format!("block {} has size {}", blk.name, sm.nrows()));
            }
            for a in 0..sm.nrows() {
                for b in 0..sm.ncols() {
                    m[(global(a), global(b))] = sm[(a, b)];
                }
            }
        }
        debug_assert!(matches!(blk.shape, Shape::Sym(_) | Shape::Full(_)));
        mats.push(m);
    }
    let t = solved.iter().map(|(_, d)| d.t).fold(f64::INFINITY, f64::min);
    Ok(Decision { mats, t })
}

/// The cascade certificate of `problem` (validated by the caller).
pub(crate) fn certify(
    problem: &CertifyProblem,
    opts: &Options,
    t0: Instant,
) -> Result<(Certificate, Option<Solution>), CertifyError> {
    if opts.channels != 1 {
        return Err(CertifyError::CascadeChannels);
    }
    let n = problem.followers();
    let modes = variant_modes(problem, opts.variant)?;
    let decomposition = decompose(&modes);
    let largest = decomposition.largest_block();
    if largest > MAX_FULL_FOLLOWERS {
        let members = decomposition.blocks.iter().find(|b| b.len() == largest).expect("largest exists");
        let list: Vec<String> = one_based(members).iter().map(ToString::to_string).collect();
        return Err(CertifyError::BlockTooLarge { size: largest, max: MAX_FULL_FOLLOWERS, members: list.join(", ") });
    }
    let neutral = is_neutral(&modes, problem.gains.gamma);
    let mut summary = CascadeSummary {
        blocks: decomposition.blocks.len(),
        largest_block: largest,
        distinct: 0,
        depth: decomposition.level.iter().max().map_or(0, |l| l + 1),
        scaling: None,
        failed_block: None,
    };
    // Solve each distinct block once (a tree of 64 over 4 modes has a handful).
    let mut cache: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut solved: Vec<(Layout, Decision)> = Vec::new();
    let mut of_block: Vec<usize> = Vec::with_capacity(decomposition.blocks.len());
    let mut totals = Totals { symmetry: 1, ..Totals::default() };
    let mut margin = f64::INFINITY;
    for members in &decomposition.blocks {
        let sub_modes: Vec<TopologyMode> = modes.iter().map(|m| restrict(m, members)).collect();
        let k = key(&sub_modes);
        if let Some(&i) = cache.get(&k) {
            of_block.push(i);
            continue;
        }
        let sub_problem = CertifyProblem { modes: sub_modes, ..problem.clone() };
        let sub_sys = ErrorSystem::new(&sub_problem.modes, problem.gains, 1);
        let (c, sol) = solve_system(&sub_problem, &sub_sys, opts, neutral, t0)?;
        totals.add(&c);
        summary.distinct += 1;
        let (RunVerdict::Certified, Some(sol)) = (&c.verdict, sol) else {
            let refusal = match c.verdict.clone() {
                RunVerdict::NotCertified(r) => r,
                // Certified without matrices: never (a certified solve returns them).
                RunVerdict::Certified => {
                    Reason::CertificationFailed { error: "internal: a certified block without its matrices".into() }
                        .into()
                }
            };
            summary.failed_block = Some(one_based(members));
            let verdict = RunVerdict::NotCertified(refusal.in_block(one_based(members)));
            let failed = totals.certificate(problem, opts, t0, verdict, c.status, c.check, c.margin);
            return Ok((Certificate { cascade: Some(summary), ..failed }, None));
        };
        margin = margin.min(c.margin);
        cache.insert(k, solved.len());
        of_block.push(solved.len());
        solved.push(sol);
    }
    // Assemble and check the whole formation's LMI in scaled coordinates.
    let levels = decomposition.follower_levels(n);
    let per_block: Vec<&(Layout, Decision)> = of_block.iter().map(|&i| &solved[i]).collect();
    let first = scaled_system(&modes, problem.gains, &levels, 1.0);
    let mut report = None;
    let mut verdict = RunVerdict::from(Reason::AssembledCheckFailed);
    let mut solution = None;
    if let Some(sys) = first {
        let mut setup = Setup::new(problem, &sys, &Options { symmetry: false, ..*opts });
        setup.neutral = neutral;
        let layout = setup.check_layout();
        let decision = assemble(&layout, n, &decomposition, &per_block).map_err(CertifyError::Solver)?;
        for s in SCALINGS {
            let Some(sys) = scaled_system(&modes, problem.gains, &levels, s) else { continue };
            let mut setup = Setup::new(problem, &sys, &Options { symmetry: false, ..*opts });
            setup.neutral = neutral;
            let r = check::check(&setup, &layout, &decision, opts.lmi_tol, opts.pos_tol);
            let passed = r.passed;
            if passed || report.is_none() {
                report = Some(r.clone());
            }
            if passed {
                summary.scaling = Some(s);
                verdict = RunVerdict::Certified;
                break;
            }
        }
        solution = Some(Solution { layout, decision, cascade_scaling: summary.scaling });
    } else {
        verdict = Reason::BlockOrder.into();
    }
    let certified = verdict.is_certified();
    let certificate = totals.certificate(problem, opts, t0, verdict, SolverStatus::Solved, report, margin);
    let certificate = Certificate { cascade: Some(summary), ..certificate };
    Ok((certificate, if certified { solution } else { None }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{mode_from_edges, sets};

    #[test]
    fn chain_splits_into_single_followers_in_order() {
        let edges: Vec<(usize, usize)> = (0..5).map(|i| (i, i + 1)).collect();
        let d = decompose(&[mode_from_edges(5, &edges)]);
        assert_eq!(d.blocks, vec![vec![0], vec![1], vec![2], vec![3], vec![4]]);
        assert_eq!(d.level, vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn cycles_become_one_block_and_levels_follow_the_longest_chain() {
        // 0→1, 1→2, 2→3, 3→2 (cycle {2,3}), 1→4, 3→4, 0→5.
        let md = mode_from_edges(5, &[(0, 1), (1, 2), (2, 3), (3, 2), (1, 4), (3, 4), (0, 5)]);
        let d = decompose(&[md]);
        let pos = |f: usize| d.blocks.iter().position(|b| b.contains(&(f - 1))).unwrap();
        assert_eq!(d.blocks[pos(2)], vec![1, 2]);
        assert_eq!(d.blocks.len(), 4);
        assert!(pos(1) < pos(2) && pos(2) < pos(4));
        assert_eq!(d.level[pos(1)], 0);
        assert_eq!(d.level[pos(5)], 0);
        assert_eq!(d.level[pos(2)], 1);
        assert_eq!(d.level[pos(4)], 2, "the longest chain 1 → {{2,3}} → 4");
    }

    #[test]
    fn long_chain_does_not_overflow_the_stack() {
        // Recursive Tarjan would need a stack frame per follower of the chain.
        let n = 2000;
        let edges: Vec<(usize, usize)> = (0..n).map(|i| (i, i + 1)).collect();
        let md = mode_from_edges(n, &edges);
        let d = decompose(&[md]);
        assert_eq!(d.blocks.len(), n);
        assert_eq!(d.level[n - 1], n - 1);
    }

    #[test]
    fn restriction_keeps_the_in_degree_from_outside() {
        let tdma = sets::tdma();
        // Follower 2 (index 1) hears follower 1 in G2: its diagonal block is [1].
        let r = restrict(&tdma[1], &[1]);
        assert_eq!(r.l1[(0, 0)], 1.0);
        assert_eq!(r.l2[(0, 0)], 0.0);
        let r = restrict(&tdma[0], &[0]);
        assert_eq!((r.l1[(0, 0)], r.l2[(0, 0)]), (0.0, 1.0));
    }

    #[test]
    fn scaling_multiplies_links_between_levels() {
        let md = mode_from_edges(2, &[(0, 1), (1, 2)]);
        let g = crate::Gains::PAPER;
        let sys = scaled_system(&[md.clone()], g, &[0, 1], 0.5).unwrap();
        let plain = ErrorSystem::new(&[md], g, 1);
        let (b, c) = &sys.modes[0];
        let (b0, c0) = &plain.modes[0];
        // Row of follower 2's velocity (index 3), column of follower 1's position (0).
        assert_eq!(b[(3, 0)], 0.5 * b0[(3, 0)]);
        assert_eq!(b[(3, 1)], b0[(3, 1)], "own position unchanged");
        assert_eq!(c[(3, 2)], 0.5 * c0[(3, 2)]);
        // A link against the order is refused, and so is a scaling that would flush a link.
        assert!(scaled_system(&[mode_from_edges(2, &[(0, 2), (2, 1)])], g, &[0, 1], 0.5).is_none());
        assert!(scaled_system(&[mode_from_edges(2, &[(0, 1), (1, 2)])], g, &[0, 200], 1e-2).is_none());
    }
}
