//! The predictor law's certificate (docs/predictor-law.md §3) against a second code
//! path: the law's linear error system simulated step by step from its definition
//! (predicted samples, own present state, mean acceleration fed forward; not from the
//! own-loop matrices), its exact spectra at constant lags and over one TDMA cycle, and
//! switched sample paths over many seeds. Every certified point of a gain grid is
//! checked against the exact spectrum, and every refused one is shown unstable.

use certify::predictor::{
    certify_predictor, in_degrees, own_loop, radius_2x2, sampled_chain, second_moment_radius, PredictorPhase,
    PredictorRefusal,
};
use certify::problem::{mode_from_edges, sets as defaults, uniform_rates, union_mode, TopologyMode};
use nalgebra::{DMatrix, DVector};

const T: f64 = 0.05;

/// One output channel of the formation in error coordinates with the leader at constant
/// velocity (its error, rate and acceleration are 0; eq. P4 with f = 0), the predictor
/// law written out from its definition. `history[m]` holds every follower's sample
/// (e, v, u) of step m.
#[derive(Clone)]
struct ErrorSim {
    alpha: f64,
    beta: f64,
    e: Vec<f64>,
    v: Vec<f64>,
    history: Vec<Vec<[f64; 3]>>,
}

impl ErrorSim {
    fn new(alpha: f64, beta: f64, e: Vec<f64>, v: Vec<f64>) -> Self {
        ErrorSim { alpha, beta, e, v, history: Vec::new() }
    }

    /// Step n = history.len() with the samples of step n − k over `mode` (nothing
    /// delivered while n − k < 0, as on the channel).
    fn step(&mut self, k: usize, mode: &TopologyMode) {
        let n = self.history.len();
        let nf = self.e.len();
        let age = k as f64 * T;
        let mut u = vec![0.0; nf];
        if n >= k {
            let s = &self.history[n - k];
            for i in 0..nf {
                let c = mode.l2[(i, i)];
                // The leader's predicted error, rate and acceleration are 0.
                let (mut fb, mut ff, mut d) = (-c * (self.alpha * self.e[i] + self.beta * self.v[i]), 0.0, c);
                for j in (0..nf).filter(|&j| j != i) {
                    let w = -mode.l1[(i, j)];
                    if w == 0.0 {
                        continue;
                    }
                    let [ej, vj, uj] = s[j];
                    let eh = ej + age * vj + 0.5 * age * age * uj;
                    let vh = vj + age * uj;
                    fb -= w * (self.alpha * (self.e[i] - eh) + self.beta * (self.v[i] - vh));
                    ff += w * uj;
                    d += w;
                }
                u[i] = if d > 0.0 { fb + ff / d } else { 0.0 };
            }
        }
        self.history.push((0..nf).map(|i| [self.e[i], self.v[i], u[i]]).collect());
        for i in 0..nf {
            self.e[i] += T * self.v[i] + 0.5 * T * T * u[i];
            self.v[i] += T * u[i];
        }
    }

    fn norm(&self) -> f64 {
        self.e.iter().chain(&self.v).map(|x| x * x).sum::<f64>().sqrt()
    }
}

/// The exact one-step map at a constant lag k ≥ 1: the state is (e, v now; the samples
/// of the last k steps), every initial history admissible; built column by column from
/// the simulator.
fn constant_lag_map(mode: &TopologyMode, alpha: f64, beta: f64, k: usize) -> DMatrix<f64> {
    let nf = mode.l1.nrows();
    let dim = 2 * nf + 3 * nf * k;
    let mut map = DMatrix::zeros(dim, dim);
    for col in 0..dim {
        let mut x = DVector::zeros(dim);
        x[col] = 1.0;
        let mut s = ErrorSim::new(
            alpha,
            beta,
            x.rows(0, nf).iter().copied().collect(),
            x.rows(nf, nf).iter().copied().collect(),
        );
        for q in 0..k {
            let b = |i: usize| 2 * nf + 3 * nf * q + 3 * i;
            s.history.push((0..nf).map(|i| [x[b(i)], x[b(i) + 1], x[b(i) + 2]]).collect());
        }
        s.step(k, mode);
        let mut y = DVector::zeros(dim);
        for i in 0..nf {
            y[i] = s.e[i];
            y[nf + i] = s.v[i];
        }
        for (q, smp) in s.history[1..].iter().enumerate() {
            for (i, [e, v, u]) in smp.iter().enumerate() {
                let b = 2 * nf + 3 * nf * q + 3 * i;
                (y[b], y[b + 1], y[b + 2]) = (*e, *v, *u);
            }
        }
        map.set_column(col, &y);
    }
    map
}

/// The exact map over one TDMA cycle of C steps (the epoch delay m(n) = (⌊n/C⌋ − 1)·C,
/// `formation::channel`): the state is (e, v at the cycle's start; the epoch sample of
/// the cycle before, which the whole cycle uses).
fn tdma_cycle_map(mode: &TopologyMode, alpha: f64, beta: f64, c: usize) -> DMatrix<f64> {
    let nf = mode.l1.nrows();
    let dim = 5 * nf;
    let mut map = DMatrix::zeros(dim, dim);
    for col in 0..dim {
        let mut x = DVector::zeros(dim);
        x[col] = 1.0;
        let mut s = ErrorSim::new(
            alpha,
            beta,
            x.rows(0, nf).iter().copied().collect(),
            x.rows(nf, nf).iter().copied().collect(),
        );
        // History steps 0..C: only step 0 (the held epoch sample) is ever read.
        let epoch: Vec<[f64; 3]> =
            (0..nf).map(|i| [x[2 * nf + 3 * i], x[2 * nf + 3 * i + 1], x[2 * nf + 3 * i + 2]]).collect();
        s.history.push(epoch);
        s.history.extend((1..c).map(|_| vec![[f64::NAN; 3]; nf]));
        for q in 0..c {
            // Step C + q uses the sample of step 0: lag C + q.
            s.step(c + q, mode);
        }
        let new_epoch = &s.history[c];
        let mut y = DVector::zeros(dim);
        for i in 0..nf {
            y[i] = s.e[i];
            y[nf + i] = s.v[i];
            for r in 0..3 {
                y[2 * nf + 3 * i + r] = new_epoch[i][r];
            }
        }
        map.set_column(col, &y);
    }
    map
}

fn chain(n: usize) -> TopologyMode {
    let edges: Vec<(usize, usize)> = (0..n).map(|i| (i, i + 1)).collect();
    mode_from_edges(n, &edges)
}

/// A tree: follower i hears ⌊i/2⌋ (0 = the leader), weights 1; and a DAG with two
/// in-links per follower (0→1, 0→2, {1,2}→3, {2,3}→4, {3,4}→5).
fn graphs() -> Vec<(&'static str, TopologyMode)> {
    let tree: Vec<(usize, usize)> = (1..=7).map(|i| (i / 2, i)).collect();
    let dag = [(0, 1), (0, 2), (1, 3), (2, 3), (2, 4), (3, 4), (3, 5), (4, 5)];
    vec![
        ("union of the TDMA set", union_mode(&defaults::tdma())),
        ("chain 6", chain(6)),
        ("tree 7", mode_from_edges(7, &tree)),
        ("dag 5", mode_from_edges(5, &dag)),
    ]
}

fn max_own_radius(mode: &TopologyMode, alpha: f64, beta: f64) -> f64 {
    in_degrees(mode).iter().map(|&d| radius_2x2(&own_loop(alpha, beta, d, T))).fold(0.0, f64::max)
}

#[test]
fn own_loop_is_the_zoh_double_integrator() {
    // Stepping the double integrator by hand: e' = e + T v + ½T² u, v' = v + T u,
    // u = −d(α e + β v).
    let (a, b, d) = (0.0273, 0.8375, 2.0);
    let f = own_loop(a, b, d, T);
    for (e, v) in [(1.0, 0.0), (0.0, 1.0), (0.3, -2.0)] {
        let u = -d * (a * e + b * v);
        let (e1, v1) = (e + T * v + 0.5 * T * T * u, v + T * u);
        assert!((f[(0, 0)] * e + f[(0, 1)] * v - e1).abs() < 1e-15);
        assert!((f[(1, 0)] * e + f[(1, 1)] * v - v1).abs() < 1e-15);
    }
    // Closed-form radius against nalgebra's eigenvalues.
    for (a, b, d) in [(0.0273, 0.8375, 1.0), (1e-4, 0.015, 1.0), (3.0, 30.0, 2.0), (40.0, 1.0, 1.0), (0.0, 0.0, 0.0)] {
        let m = own_loop(a, b, d, T);
        let r = m.clone().complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!((radius_2x2(&m) - r).abs() < 1e-12, "{a} {b} {d}: {} vs {r}", radius_2x2(&m));
    }
    // Paper gains, d = 1: the slow pole of s² + βs + α is −0.0337 s⁻¹; sampled, e^{sT}.
    let (a, b): (f64, f64) = (0.0273, 0.8375);
    let slow = (-b + (b * b - 4.0 * a).sqrt()) / 2.0;
    let r = radius_2x2(&own_loop(a, b, 1.0, T));
    assert!((r - (slow * T).exp()).abs() < 2e-6, "{r} vs {}", (slow * T).exp());
}

#[test]
fn sampled_chain_matches_the_uniform_closed_form() {
    // Λ = q(11ᵀ − K I): exp(ΛT) = e^{−KqT} I + (1 − e^{−KqT}) 11ᵀ/K.
    let (k, q) = (4, 0.5);
    let p = sampled_chain(&uniform_rates(k, q), T);
    let x = (-(k as f64) * q * T).exp();
    for i in 0..k {
        for j in 0..k {
            let want = if i == j { x } else { 0.0 } + (1.0 - x) / k as f64;
            assert!((p[(i, j)] - want).abs() < 1e-14, "{i} {j}");
        }
    }
}

#[test]
fn second_moment_radius_by_hand_and_by_monte_carlo() {
    // One mode: the operator is F ⊗ F, radius ρ(F)².
    let f = own_loop(0.0273, 0.8375, 1.0, T);
    let one = second_moment_radius(&[f.clone()], &DMatrix::from_element(1, 1, 1.0));
    assert!((one - radius_2x2(&f).powi(2)).abs() < 1e-12);
    // Scalar modes a_k with P: the operator is [p_kj a_k²] (row j, column k); two modes,
    // a = (0.5, 1.2), P = [0.9 0.1; 0.3 0.7]: the radius of [[0.9·0.25, 0.3·1.44],
    // [0.1·0.25, 0.7·1.44]] from its trace and determinant.
    let fs = [DMatrix::from_element(1, 1, 0.5), DMatrix::from_element(1, 1, 1.2)];
    let p = DMatrix::from_row_slice(2, 2, &[0.9, 0.1, 0.3, 0.7]);
    let m: DMatrix<f64> = DMatrix::from_row_slice(2, 2, &[0.9 * 0.25, 0.3 * 1.44, 0.1 * 0.25, 0.7 * 1.44]);
    let (tr, det) = (m.trace(), m.determinant());
    let want = (tr + (tr * tr - 4.0 * det).sqrt()) / 2.0;
    let got = second_moment_radius(&fs, &p);
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    // Monte Carlo: E[z(n)²] over 400 000 paths from mode 0 against the operator's
    // recursion Q(n+1) = M Q(n), Q(0) = (1, 0), E[z(n)²] = Q_0(n) + Q_1(n).
    let mut rng = Xs(7);
    let (n, paths) = (20, 400_000);
    let mut sum = 0.0;
    for _ in 0..paths {
        let (mut z, mut mode) = (1.0f64, 0usize);
        for _ in 0..n {
            z *= [0.5, 1.2][mode];
            mode = if rng.next() < p[(mode, 0)] { 0 } else { 1 };
        }
        sum += z * z;
    }
    let q = m.pow(n as u32) * DVector::from_vec(vec![1.0, 0.0]);
    let exact = q.sum();
    let mc = sum / paths as f64;
    assert!((mc - exact).abs() < 0.05 * exact, "Monte Carlo {mc} vs the operator's {exact}");
}

#[test]
fn the_constant_lag_spectrum_is_the_own_loops_on_acyclic_graphs() {
    // The exact spectrum of the whole sampled system at a constant lag k (every initial
    // history, the law from its definition) equals the largest own-loop radius: the
    // delay drops out on acyclic graphs, which is the claim of §3 (i).
    for (name, mode) in graphs() {
        for (a, b) in [(0.0273, 0.8375), (0.003, 0.1), (1e-4, 0.015)] {
            let want = max_own_radius(&mode, a, b);
            for k in [1usize, 4, 17] {
                let r = certify::spectral_radius(&constant_lag_map(&mode, a, b, k));
                assert!((r - want).abs() < 1e-6, "{name} ({a}, {b}) k = {k}: {r} vs own loops {want}");
            }
        }
    }
}

#[test]
fn the_tdma_cycle_spectrum_is_the_own_loops_to_the_cycle() {
    // The exact periodic system of the TDMA epoch channel (C = 400 steps, ages 20–40 s):
    // the cycle map's radius is max ρ(F(d_i))^C.
    let c = 400;
    for (name, mode) in graphs() {
        for (a, b) in [(0.0273, 0.8375), (0.003, 0.1), (1e-4, 0.015)] {
            let r = certify::spectral_radius(&tdma_cycle_map(&mode, a, b, c));
            let want = max_own_radius(&mode, a, b).powi(c as i32);
            assert!((r - want).abs() < 1e-6 * want.max(1e-3), "{name} ({a}, {b}): {r} vs {want}");
        }
    }
}

#[test]
fn every_certified_point_of_a_gain_grid_is_stable_and_every_refused_one_unstable() {
    // α, β over four decades and into the region where the sampled own loop fails
    // (α d T², β d T of order 1); fixed topology (the union phase): the verdict against
    // the exact constant-lag spectrum at k = 1 and 17 and the TDMA cycle map.
    let (mut certified, mut refused) = (0, 0);
    for (name, mode) in graphs() {
        for &a in &[1e-4, 1e-2, 1.0, 100.0, 600.0, 2000.0] {
            for &b in &[1e-3, 0.1, 10.0, 25.0, 45.0] {
                let verdict = certify_predictor(&[mode.clone()], &DMatrix::zeros(1, 1), a, b, T, PredictorPhase::Union);
                let spectra = [1usize, 17].map(|k| certify::spectral_radius(&constant_lag_map(&mode, a, b, k)));
                let cycle = certify::spectral_radius(&tdma_cycle_map(&mode, a, b, 40));
                match verdict {
                    Ok(c) => {
                        certified += 1;
                        assert!(
                            spectra.iter().all(|&r| r < 1.0) && cycle < 1.0,
                            "{name} ({a}, {b}) certified {c:?} but spectra {spectra:?}, cycle {cycle}"
                        );
                    }
                    Err(PredictorRefusal::OwnLoop { radius, .. }) => {
                        refused += 1;
                        assert!(radius >= 1.0 - 1e-9);
                        assert!(
                            spectra.iter().all(|&r| r >= 1.0 - 1e-6),
                            "{name} ({a}, {b}) refused but spectra {spectra:?}"
                        );
                    }
                    Err(e) => panic!("{name} ({a}, {b}): {e}"),
                }
            }
        }
    }
    assert!(certified > 20 && refused > 5, "{certified} certified, {refused} refused: the grid must reach both");
}

#[test]
fn paper_and_tdma_sets_are_certified_and_a_cycle_or_bad_input_is_refused() {
    let tdma = defaults::tdma();
    let rates = uniform_rates(4, 0.5);
    for (a, b) in [(0.0273, 0.8375), (1e-3, 0.05), (1e-4, 0.015)] {
        for phase in [PredictorPhase::Switching, PredictorPhase::Union] {
            let c =
                certify_predictor(&tdma, &rates, a, b, T, phase).unwrap_or_else(|e| panic!("{a} {b} {phase:?}: {e}"));
            assert!(c.radius < 1.0);
        }
    }
    let pairs = defaults::pairs();
    let e = certify_predictor(&pairs, &uniform_rates(pairs.len(), 0.5), 0.0273, 0.8375, T, PredictorPhase::Union);
    assert!(matches!(e, Err(PredictorRefusal::Cyclic { .. })), "{e:?}");
    let e = certify_predictor(&tdma, &rates, 2000.0, 60.0, T, PredictorPhase::Union);
    assert!(matches!(e, Err(PredictorRefusal::OwnLoop { .. })), "{e:?}");
    for (a, b) in [(0.0, 1.0), (1.0, f64::NAN), (-1.0, 1.0)] {
        let e = certify_predictor(&tdma, &rates, a, b, T, PredictorPhase::Union);
        assert!(matches!(e, Err(PredictorRefusal::BadGains { .. })), "{e:?}");
    }
    let e = certify_predictor(&tdma, &rates, 0.0273, 0.8375, 0.0, PredictorPhase::Union);
    assert!(matches!(e, Err(PredictorRefusal::BadPeriod { .. })), "{e:?}");
    let bad_rates = DMatrix::from_element(4, 4, 0.5);
    let e = certify_predictor(&tdma, &bad_rates, 0.0273, 0.8375, T, PredictorPhase::Switching);
    assert!(matches!(e, Err(PredictorRefusal::BadRates { .. })), "{e:?}");
    let orphan = mode_from_edges(3, &[(0, 1), (1, 2)]);
    let e = certify_predictor(&[orphan], &DMatrix::zeros(1, 1), 0.0273, 0.8375, T, PredictorPhase::Union);
    assert!(matches!(e, Err(PredictorRefusal::NoSpanningTree)), "{e:?}");
    // A chain of 16: every hop's own loop is the same, certified.
    assert!(certify_predictor(&[chain(16)], &DMatrix::zeros(1, 1), 0.0273, 0.8375, T, PredictorPhase::Union).is_ok());
}

#[test]
fn a_cycle_among_followers_can_lose_stability_with_the_delay() {
    // Why acyclicity is required: followers 1 ↔ 2, 1 pinned. The cycle keeps delayed
    // terms inside a block, and at a long constant lag the exact spectrum leaves the
    // unit circle although every own loop is stable.
    let ring = mode_from_edges(2, &[(0, 1), (1, 2), (2, 1)]);
    let (a, b) = (0.0273, 0.8375);
    assert!(max_own_radius(&ring, a, b) < 1.0);
    let short = certify::spectral_radius(&constant_lag_map(&ring, a, b, 1));
    let long = certify::spectral_radius(&constant_lag_map(&ring, a, b, 60));
    assert!(short < 1.0, "{short}");
    assert!(long > 1.0, "a 3 s lag should destabilise the cycle: {long}");
    let e = certify_predictor(&[ring], &DMatrix::zeros(1, 1), a, b, T, PredictorPhase::Union);
    assert!(matches!(e, Err(PredictorRefusal::Cyclic { .. })), "{e:?}");
}

/// A small seeded generator for the switched paths (xorshift64*).
struct Xs(u64);
impl Xs {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn certified_points_decay_on_switched_sample_paths_over_many_seeds() {
    // The paper's channel: Markov switching over the TDMA set (0.5 /s, sampled on the
    // grid: P = exp(ΛT)), lag k(n) = max(1, ⌈0.8|sin t_n| / T⌉); 64 seeds × 2000 s per
    // certified gain set; the error must decay by 10⁻⁶.
    let modes = defaults::tdma();
    let rates = uniform_rates(4, 0.5);
    let p = sampled_chain(&rates, T);
    for (a, b) in [(0.0273, 0.8375), (0.003, 0.1)] {
        certify_predictor(&modes, &rates, a, b, T, PredictorPhase::Switching).unwrap();
        let mut worst: f64 = 0.0;
        for seed in 1..=64u64 {
            let mut rng = Xs(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1);
            let e0: Vec<f64> = (0..4).map(|_| 20.0 * rng.next() - 10.0).collect();
            let v0: Vec<f64> = (0..4).map(|_| rng.next() - 0.5).collect();
            let mut s = ErrorSim::new(a, b, e0, v0);
            let x0 = s.norm();
            let mut mode = (rng.next() * 4.0) as usize % 4;
            for n in 0..40_000usize {
                let tau = 0.8 * (n as f64 * T).sin().abs();
                let k = ((tau / T - 1e-9).ceil() as usize).max(1);
                s.step(k, &modes[mode]);
                let r = rng.next();
                let mut acc = 0.0;
                for j in 0..4 {
                    acc += p[(mode, j)];
                    if r < acc {
                        mode = j;
                        break;
                    }
                }
            }
            worst = worst.max(s.norm() / x0);
        }
        assert!(worst < 1e-6, "({a}, {b}): worst |x(2000 s)|/|x0| = {worst:e}");
    }
    // The TDMA epoch channel on the union, lag 20–40 s (C = 400), 16 seeds × 4000 s.
    let g = union_mode(&modes);
    for (a, b) in [(0.003, 0.1), (1e-3, 0.05)] {
        certify_predictor(&[g.clone()], &DMatrix::zeros(1, 1), a, b, T, PredictorPhase::Union).unwrap();
        let mut worst: f64 = 0.0;
        for seed in 1..=16u64 {
            let mut rng = Xs(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1);
            let e0 = (0..4).map(|_| 20.0 * rng.next() - 10.0).collect();
            let mut s = ErrorSim::new(a, b, e0, vec![0.0; 4]);
            let x0 = s.norm();
            for n in 0..80_000usize {
                s.step(n % 400 + 400, &g);
            }
            worst = worst.max(s.norm() / x0);
        }
        assert!(worst < 1e-3, "TDMA ({a}, {b}): {worst:e}");
    }
}
