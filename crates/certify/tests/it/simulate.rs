//! Monte-Carlo sanity check of the Markov certificate (not a proof; docs §10):
//! sample paths of (28) under Markov switching with `τ(t) = 0.4 + 0.4 sin t`
//! (`0 ≤ τ ≤ 0.8`, `τ̇ ≤ 0.4`) must decay where the LMI certifies.

use certify::problem::sets;
use certify::{variant_system, CertifyProblem, Options};
use nalgebra::{DMatrix, DVector};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Explicit Euler on a grid `dt`; delayed values by linear interpolation of the
/// stored `x` and `ẋ`; constant initial history `x0`, `ẋ = 0` for `t ≤ 0`.
/// Returns `|x(T)| / |x0|` per path.
fn simulate(p: &CertifyProblem, tau: impl Fn(f64) -> f64, t_end: f64, dt: f64, paths: usize, seed: u64) -> Vec<f64> {
    simulate2(p, &tau, &tau, t_end, dt, paths, seed)
}

/// As [`simulate`], with a separate delay `tau_n` for the neutral term `C Ė(t − τ_n)`.
fn simulate2(
    p: &CertifyProblem,
    tau: &dyn Fn(f64) -> f64,
    tau_n: &dyn Fn(f64) -> f64,
    t_end: f64,
    dt: f64,
    paths: usize,
    seed: u64,
) -> Vec<f64> {
    let sys = variant_system(p, &Options::default()).unwrap();
    let n = sys.dim();
    let steps = (t_end / dt) as usize;
    let nm = sys.modes.len();
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    for _ in 0..paths {
        let x0 = DVector::from_fn(n, |_, _| rng.next() * 2.0 - 1.0);
        let mut xs: Vec<DVector<f64>> = Vec::with_capacity(steps + 1);
        let mut dxs: Vec<DVector<f64>> = Vec::with_capacity(steps + 1);
        xs.push(x0.clone());
        let mut mode = (rng.next() * nm as f64) as usize % nm;
        let at = |v: &Vec<DVector<f64>>, s: f64, init: &DVector<f64>| -> DVector<f64> {
            if s <= 0.0 {
                return init.clone();
            }
            let k = (s / dt).floor() as usize;
            let f = s / dt - k as f64;
            if k + 1 >= v.len() {
                return v[v.len() - 1].clone();
            }
            &v[k] * (1.0 - f) + &v[k + 1] * f
        };
        let zero = DVector::zeros(n);
        for k in 0..steps {
            let t = k as f64 * dt;
            // Markov switching: leave mode with probability −λ_kk dt, uniformly to the others.
            let leave = -p.rates[(mode, mode)] * dt;
            if rng.next() < leave {
                let mut u = rng.next() * -p.rates[(mode, mode)];
                for j in 0..nm {
                    if j != mode {
                        u -= p.rates[(mode, j)];
                        if u <= 0.0 {
                            mode = j;
                            break;
                        }
                    }
                }
            }
            let s = t - tau(t);
            let xd = at(&xs, s, &x0);
            let sn = t - tau_n(t);
            let dxd = if sn <= 0.0 { zero.clone() } else { at(&dxs, sn, &zero) };
            let (b, c): &(DMatrix<f64>, DMatrix<f64>) = &sys.modes[mode];
            let dx = &sys.a * &xs[k] + b * xd + c * dxd;
            let next = &xs[k] + &dx * dt;
            dxs.push(dx);
            xs.push(next);
        }
        out.push(xs[steps].norm() / x0.norm());
    }
    out
}

#[test]
fn certified_tdma_markov_paths_decay() {
    let p = sets::paper_problem(sets::tdma());
    let ratios = simulate(&p, |t| 0.4 + 0.4 * t.sin(), 600.0, 0.02, 6, 7);
    println!("tdma |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r < 1e-3), "{ratios:?}");
}

/// Negative control: the fixed union of the pairs set with a constant delay of
/// 0.8 s, beyond its exact margin τ* = 0.588 s, must grow.
#[test]
fn fixed_pairs_union_beyond_exact_margin_grows() {
    let u = certify::problem::union_mode(&sets::pairs());
    let p = CertifyProblem { modes: vec![u], rates: DMatrix::zeros(1, 1), ..sets::paper_problem(sets::pairs()) };
    let ratios = simulate(&p, |_| 0.8, 300.0, 0.005, 2, 7);
    println!("fixed pairs union |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r > 10.0), "{ratios:?}");
}

/// Conservatism on record: the pairs set under Markov switching is *not*
/// certified at h = 0.8 (§10), yet sample paths with τ ≡ 0.8 decay.
#[test]
fn pairs_markov_paths_decay_although_not_certified() {
    let p = sets::paper_problem(sets::pairs());
    let ratios = simulate(&p, |_| 0.8, 600.0, 0.02, 6, 7);
    println!("pairs |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r < 1e-3), "{ratios:?}");
}

/// The sampled channel (docs §5.1): positions/velocities held on a 0.05 s grid
/// with 0.8 s transport delay (sawtooth τ ∈ [0.8, 0.85), τ̇ = 1), accelerations
/// played out with a constant 0.85 s delay. Certified for TDMA (Markov,
/// `Unbounded` + constant neutral delay); sample paths decay.
#[test]
fn sampled_channel_with_constant_acceleration_delay_decays() {
    let p = sets::paper_problem(sets::tdma());
    let saw = |t: f64| 0.8 + t.rem_euclid(0.05);
    let ratios = simulate2(&p, &saw, &|_| 0.85, 600.0, 0.005, 3, 11);
    println!("tdma sampled |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r < 1e-3), "{ratios:?}");
}

/// The modem channel's epoch delay (docs/certification.md §15): a sawtooth from one
/// cycle to two, τ(t) = t − 20(⌊t/20⌋ − 1) s, slope 1, on the fixed union. The gains of
/// `scenarios/paper-tdma-modem.toml` are certified for h_d = 40 s: sample paths decay;
/// the paper's gains, not certified there, grow (the refusal is not vacuous).
#[test]
fn modem_epoch_sawtooth_certified_gains_decay_and_paper_gains_grow() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-tdma-modem.toml");
    let (_, p) = certify::scenario::load(&path, formation::control::ControlLaw::Pd).unwrap();
    let epoch = |t: f64| if t < 20.0 { t + 20.0 } else { t - 20.0 * ((t / 20.0).floor() - 1.0) };
    let ratios = simulate(&p, epoch, 8000.0, 0.1, 8, 21);
    println!("tdma modem, certified gains |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r < 1e-3), "{ratios:?}");
    let paper = CertifyProblem { gains: certify::Gains::PAPER, ..p };
    let ratios = simulate(&paper, epoch, 400.0, 0.01, 2, 21);
    println!("tdma modem, paper gains |x(T)|/|x0| = {ratios:?}");
    assert!(ratios.iter().all(|&r| r > 10.0), "{ratios:?}");
}

/// Links dealt round-robin to 4 modes (link `l` → mode `l mod 4`), as the generated
/// TDMA scenarios do.
fn round_robin(n: usize, links: &[(usize, usize)]) -> Vec<certify::TopologyMode> {
    (0..4)
        .map(|m| {
            let e: Vec<(usize, usize)> =
                links.iter().enumerate().filter(|(l, _)| l % 4 == m).map(|(_, &e)| e).collect();
            certify::problem::mode_from_edges(n, &e)
        })
        .collect()
}

/// The cascade certificate (docs §14) for N = 8 (chain) and 16 (binary tree) at the
/// paper's channel, h_d = 0.85 s, r = 0.8: certified, and sample paths of (28) under
/// Markov switching with τ(t) = 0.8|sin t| decay for every seed.
#[test]
fn cascade_certified_formations_of_8_and_16_decay_over_many_seeds() {
    let chain: Vec<(usize, usize)> = (0..8).map(|i| (i, i + 1)).collect();
    let tree: Vec<(usize, usize)> = (1..=16).map(|i| ((i - 1) / 2, i)).collect();
    for (name, n, links) in [("chain-8", 8, chain), ("tree-16", 16, tree)] {
        let p = CertifyProblem { h_d: 0.85, ..sets::paper_problem(round_robin(n, &links)) };
        let c = certify::certify(&p, &Options::default()).unwrap();
        assert!(c.is_certified() && c.method == certify::Method::Cascade, "{name}: {:?}", c.verdict);
        let ratios = simulate(&p, |t| 0.8 * t.sin().abs(), 1000.0, 0.02, 8, 2022 + n as u64);
        println!("{name} |x(T)|/|x0| = {ratios:?}");
        assert!(ratios.iter().all(|&r| r < 1e-6), "{name}: {ratios:?}");
    }
}
