//! The sampled (modem) channel's mean-square verdict (`certify::sampled`,
//! docs/certification.md §18) against independent checks: the dense one-mode radius of
//! lossless TDMA, Monte Carlo of the same discrete system driven by the modem channel's
//! own fates, and nonlinear runs.

use std::path::Path;

use certify::sampled::{spectral_radius, LawForm, SampledProblem};
use formation::control::ControlLaw;
use formation::scenario::Scenario;
use nalgebra::{DMatrix, DVector};

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    formation::files::load_scenario(&path).unwrap()
}

fn problem(s: &Scenario) -> SampledProblem {
    certify::scenario::sampled_problem(s, LawForm::Pd).unwrap()
}

#[test]
fn lossless_tdma_is_the_one_mode_radius_squared_and_agrees_with_the_lmi() {
    let s = scenario("paper-tdma-modem.toml");
    let p = problem(&s);
    assert!(p.arrivals.pass.iter().all(|&q| q == 1.0), "{:?}", p.arrivals.pass);
    assert!(p.arrivals.burst.is_none());
    let (a0, al) = p.cycle_matrices();
    let a = al.iter().fold(a0, |acc, x| acc + x);
    let one_mode = spectral_radius(&a).unwrap();
    let v = p.verdict().unwrap();
    // A is block triangular over the followers (an acyclic union of identical blocks), so
    // ρ(A) = max ρ(A_ii), each from a small non-defective block: the tight check. The
    // dense ρ(A) sees the same eigenvalue N times in a Jordan-like chain and is computed
    // only to ~1e-7 (measured: 0.62357404 vs 0.62357415 squared).
    let d = p.states_per_follower();
    let diag = (0..p.followers)
        .map(|f| spectral_radius(&a.view((d * f, d * f), (d, d)).into_owned()).unwrap())
        .fold(0.0, f64::max);
    // (The union is the tree 0→1→2, 0→4→3: every strongly connected block one follower.)
    assert!(p.blocks().iter().all(|b| b.len() == 1), "{:?}", p.blocks());
    assert!((v.radius - diag * diag).abs() < 1e-9, "{} vs {}²", v.radius, diag);
    assert!((v.radius - one_mode * one_mode).abs() < 1e-6 * v.radius, "{} vs {}² (dense)", v.radius, one_mode);
    // The LMI certifies these gains for every delay in [0, 40 s] (§15); the sawtooth is
    // one of them, so the exact test must agree.
    assert!(v.mean_square_stable, "{v:?}");
    assert_eq!(v.run_verdict(), certify::RunVerdict::Certified);
    assert!(certify::scenario::channel_refusal(&s).is_none());
    // The paper's gains: exact margin 1.83 s on this union, far below 20–40 s.
    let mut paper = p.clone();
    (paper.alpha, paper.beta) = (0.0273, 0.8375);
    let pv = paper.verdict().unwrap();
    assert!(!pv.mean_square_stable);
    // The refusal as data: the law and ρ.
    assert_eq!(
        pv.run_verdict(),
        certify::RunVerdict::from(certify::Reason::SampledUnstable { law: pv.law, radius: pv.radius })
    );
    assert!(pv.radius >= 1.0, "{pv:?}");
}

#[test]
fn monte_carlo_of_the_modem_fates_agrees_with_the_second_moment() {
    // ALOHA + Gilbert–Elliott + SNR (the shipped lossy scenario), followers 1 and 2 of the
    // chain 0→1→2 predicted exactly by their pair operator (§18 [S4]): E|z_{1,2}|² at
    // each cycle, against 10⁴ paths of z_{j+1} = A(δ_j) z_j, δ_j the links up from
    // `formation::modem::ModemChannel` with the vehicles at their slots.
    let mut s = scenario("paper-aloha-modem.toml");
    s.gains.alpha = 4e-4;
    s.gains.beta = 0.03;
    let p = problem(&s);
    let (a0, al) = p.cycle_matrices();
    let d = p.states_per_follower();
    let t = p.pair_operator(&[0, 1], &[0, 1]).unwrap();
    let block = (2 * d) * (2 * d);
    let modes = t.nrows() / block;
    assert_eq!(modes, 4, "links 0→1 and 1→2 with bursts");
    let g = p.arrivals.burst.unwrap();
    let bad = g.good_to_bad / (g.good_to_bad + g.bad_to_good);
    // z₀ = e₁ + e₂ positions (deterministic), GE stationary and independent per link.
    let mut z0 = DVector::zeros(4 * d);
    z0[0] = 1.0;
    z0[d] = 1.0;
    let sub: Vec<usize> = (0..2 * d).collect();
    let x0 = DMatrix::from_fn(2 * d, 2 * d, |i, j| z0[sub[i]] * z0[sub[j]]);
    let mut y = DVector::zeros(t.nrows());
    for h in 0..modes {
        let w = (0..2).map(|k| if (h >> k) & 1 == 1 { bad } else { 1.0 - bad }).product::<f64>();
        for c in 0..2 * d {
            for r in 0..2 * d {
                y[h * block + c * 2 * d + r] = w * x0[(r, c)];
            }
        }
    }
    let cycles = 40;
    let trace = |y: &DVector<f64>| {
        (0..modes).map(|h| (0..2 * d).map(|i| y[h * block + i * 2 * d + i]).sum::<f64>()).sum::<f64>()
    };
    let mut predicted = vec![trace(&y)];
    for _ in 0..cycles {
        y = &t * y;
        predicted.push(trace(&y));
    }
    // Monte Carlo over the whole formation (followers 3 and 4 interfere at the receivers).
    let m = s.modem().cloned().unwrap();
    let c = s.channel.cycle_steps().unwrap();
    let slots: Vec<[f64; 3]> = s.offsets.iter().map(|o| [o[0], o[1], o[2]]).collect();
    let links = &s.topology.union.links;
    let paths = 10_000;
    let mut sum = vec![0.0; cycles + 1];
    let mut sum2 = vec![0.0; cycles + 1];
    for path in 0..paths {
        let mut modem = formation::modem::ModemChannel::new(
            m.clone(),
            s.run.control_period,
            c,
            s.topology.union.clone(),
            1000 + path as u64,
        );
        let n = 4 * d;
        let mut z = DVector::zeros(n);
        z[0] = 1.0;
        z[d] = 1.0;
        for k in 0..=cycles {
            let e: f64 = (0..2 * d).map(|i| z[i] * z[i]).sum();
            sum[k] += e;
            sum2[k] += e * e;
            if k == cycles {
                break;
            }
            modem.begin_step((k as u64 + 1) * c, |v, _| Some(slots[v]));
            let mut a = a0.clone();
            for up in &modem.links_up().links {
                let l = links.iter().position(|x| x.from == up.from && x.to == up.to).unwrap();
                a += &al[l];
            }
            z = a * z;
        }
    }
    for k in 0..=cycles {
        let mean = sum[k] / paths as f64;
        let se = ((sum2[k] / paths as f64 - mean * mean).max(0.0) / paths as f64).sqrt();
        assert!(
            (mean - predicted[k]).abs() <= 5.0 * se + 1e-3 * predicted[k],
            "cycle {k}: Monte Carlo {mean:.6} ± {se:.2e} vs predicted {:.6}",
            predicted[k]
        );
    }
    // The growth rate: the prediction's ratio tends to the radius of the pair operator,
    // which the verdict's pairs contain.
    let mut y2 = y.clone();
    let mut last = trace(&y2);
    let mut ratio = 0.0;
    for _ in 0..4000 {
        y2 = &t * y2;
        let now = trace(&y2);
        ratio = now / last;
        last = now;
        if !last.is_normal() {
            break;
        }
        y2 /= last;
        last = 1.0;
    }
    let rho = spectral_radius(&t).unwrap();
    assert!((ratio - rho).abs() < 1e-3 * rho, "power ratio {ratio} vs ρ {rho}");
    let mc_rate = (sum[cycles] / sum[cycles / 2]).powf(1.0 / (cycles - cycles / 2) as f64);
    let pred_rate = (predicted[cycles] / predicted[cycles / 2]).powf(1.0 / (cycles - cycles / 2) as f64);
    assert!((mc_rate - pred_rate).abs() < 0.01 * pred_rate, "growth per cycle: MC {mc_rate} vs {pred_rate}");
}

#[test]
fn aloha_joint_survival_matches_the_modem_channel() {
    // The MAC's pair moments (exact for one sender, quadrature for two) against the
    // frequencies of the modem channel itself over 2·10⁵ cycles (no losses, no SNR).
    let mut s = scenario("paper-aloha-modem.toml");
    let mut m = s.modem().cloned().unwrap();
    m.loss = None;
    m.snr = None;
    s.channel_model = formation::scenario::ChannelModel::Modem(m.clone());
    let p = problem(&s);
    let c = s.channel.cycle_steps().unwrap();
    let slots: Vec<[f64; 3]> = s.offsets.iter().map(|o| [o[0], o[1], o[2]]).collect();
    let links = s.topology.union.links.clone();
    let mut modem = formation::modem::ModemChannel::new(m, s.run.control_period, c, s.topology.union.clone(), 77);
    let cycles = 200_000u64;
    let n = links.len();
    let mut both = DMatrix::<f64>::zeros(n, n);
    for k in 1..=cycles {
        modem.begin_step(k * c, |v, _| Some(slots[v]));
        let up: Vec<bool> =
            links.iter().map(|l| modem.links_up().links.iter().any(|u| u.from == l.from && u.to == l.to)).collect();
        for a in 0..n {
            for b in 0..n {
                if up[a] && up[b] {
                    both[(a, b)] += 1.0;
                }
            }
        }
    }
    for a in 0..n {
        for b in 0..n {
            let f = both[(a, b)] / cycles as f64;
            let want = p.arrivals.joint[(a, b)];
            let se = (want * (1.0 - want) / cycles as f64).sqrt();
            assert!((f - want).abs() < 5.0 * se + 1e-4, "links {a},{b}: {f} vs {want}");
        }
    }
}

#[test]
fn the_verdict_agrees_with_nonlinear_runs() {
    // A lossy TDMA channel (Bernoulli 30 % losses per frame) and a leader on a wide
    // circle (a tiny forcing): gains with ρ < 1 bring every follower near its slot, gains
    // with ρ > 1 do not, on three seeds each (formation::sim::run; the 200-seed campaign
    // is scripts/bench-sampled.sh).
    let mut base = scenario("paper-tdma-modem.toml");
    let mut m = base.modem().cloned().unwrap();
    m.loss =
        Some(formation::modem::GilbertElliott { good_to_bad: 0.3, bad_to_good: 0.7, loss_good: 0.3, loss_bad: 0.3 });
    base.channel_model = formation::scenario::ChannelModel::Modem(m);
    // Same speed on a circle 100 times wider: the centripetal forcing 100 times smaller.
    base.leader.path.radius *= 100.0;
    base.leader.path.angular_rate /= 100.0;
    let shift = base.leader.path.radius - base.leader.path.radius / 100.0;
    base.initial.north = [base.initial.north[0] + shift, base.initial.north[1] + shift];
    base.run.duration = 3000.0;
    base.run.record_every = 200;
    // Measured radii: (1e-4, 0.015) 0.814, (2e-3, 0.02) 1.675, the paper's (0.0273,
    // 0.8375) 18.9 per cycle. The nonlinear vehicles saturate, so an unstable loop does
    // not blow up: it stays on a thrust-limited orbit (measured: 67–84 m at the start,
    // 73–255 m after 3000 s, never flagged as diverged), while the stable gains end below
    // 0.8 m. The check is therefore "converges" against "does not converge".
    for (alpha, beta, stable) in [(1e-4, 0.015, true), (2e-3, 0.02, false), (0.0273, 0.8375, false)] {
        let mut s = base.clone();
        (s.gains.alpha, s.gains.beta) = (alpha, beta);
        let v = problem(&s).verdict().unwrap();
        eprintln!("({alpha}, {beta}): {v:?}");
        assert_eq!(v.mean_square_stable, stable, "({alpha}, {beta}): {v:?}");
        for seed in [1, 2, 3] {
            s.run.seed = seed;
            let out = formation::sim::run(&s, ControlLaw::Pd, |_, _| {});
            let worst_end = out.errors.iter().map(|e| *e.last().unwrap()).fold(0.0, f64::max);
            let worst_start = out.errors.iter().map(|e| e[0]).fold(0.0, f64::max);
            eprintln!("({alpha}, {beta}) seed {seed}: {worst_start} → {worst_end}, diverged {:?}", out.diverged);
            if stable {
                assert!(
                    out.diverged.is_none() && worst_end < 0.1 * worst_start,
                    "seed {seed}: {worst_start} → {worst_end}"
                );
            } else {
                assert!(
                    out.diverged.is_some() || worst_end > 0.5 * worst_start,
                    "seed {seed}: {worst_start} → {worst_end}"
                );
            }
        }
    }
}
