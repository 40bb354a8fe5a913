//! Gain design for the sampled modem channel (`certify::design`, docs/certification.md
//! §18.1): the steady error against a long simulation of the same linear discrete
//! system, and its prediction against the nonlinear vehicles (`formation::sim::run`).

use std::path::Path;

use certify::design::{design, steady_error, DesignOptions, Helix, Objective, SAMPLES};
use certify::sampled::{LawForm, SampledProblem};
use formation::control::ControlLaw;
use formation::scenario::Scenario;
use nalgebra::DVector;

fn scenario(name: &str) -> Scenario {
    formation::files::load_scenario(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name)).unwrap()
}

fn helix(s: &Scenario) -> Helix {
    Helix { radius: s.leader.path.radius, angular_rate: s.leader.path.angular_rate }
}

/// The worst follower's RMS horizontal error over the last cycle of a long run of the
/// linear discrete system itself (z_{j+1} = A z_j − b w_j per horizontal axis, the
/// intersample error from the held command), from rest.
fn simulate_linear(p: &SampledProblem, h: Helix, cycles: usize) -> Vec<f64> {
    let (a0, al) = p.cycle_matrices();
    let mut a = a0.clone();
    for (l, m) in al.iter().enumerate() {
        assert!(p.arrivals.pass[l] == 1.0, "lossless only");
        a += m;
    }
    let d = p.states_per_follower();
    let (t, r, w) = (p.cycle, h.radius, h.angular_rate);
    // Leader per axis: x = R cos ωt, y = R sin ωt.
    let lead = |t: f64| [(r * (w * t).cos(), -r * w * (w * t).sin()), (r * (w * t).sin(), r * w * (w * t).cos())];
    let mut z = [DVector::<f64>::zeros(a.nrows()), DVector::<f64>::zeros(a.nrows())];
    let mut sq = vec![0.0; p.followers];
    let steps = SAMPLES;
    for j in 0..cycles {
        let e0 = j as f64 * t;
        let l0 = lead(e0);
        let next: Vec<DVector<f64>> = (0..2).map(|ax| &a * &z[ax]).collect();
        if j == cycles - 1 {
            for f in 0..p.followers {
                for k in 0..steps {
                    let s = t * k as f64 / steps as f64;
                    let ls = lead(e0 + s);
                    let mut e2 = 0.0;
                    for ax in 0..2 {
                        // U over the cycle from the velocity update: ė' = ė + T U − Δv.
                        // (`next` is A z, before the leader's motion is subtracted.)
                        let u = (next[ax][d * f + 1] - z[ax][d * f + 1]) / t;
                        // e is against the leader's current position: subtract its motion.
                        let e = z[ax][d * f] + s * z[ax][d * f + 1] + 0.5 * s * s * u
                            - (ls[ax].0 - l0[ax].0 - s * l0[ax].1);
                        e2 += e * e;
                    }
                    sq[f] += e2 / steps as f64;
                }
            }
        }
        let l1 = lead(e0 + t);
        for ax in 0..2 {
            let mut zn = next[ax].clone();
            for f in 0..p.followers {
                zn[d * f] -= l1[ax].0 - l0[ax].0 - t * l0[ax].1;
                zn[d * f + 1] -= l1[ax].1 - l0[ax].1;
            }
            z[ax] = zn;
        }
    }
    sq.iter().map(|x| x.sqrt()).collect()
}

#[test]
fn the_steady_error_is_that_of_a_long_linear_simulation() {
    let s = scenario("paper-tdma-modem.toml");
    let h = helix(&s);
    for (alpha, beta, gamma, law) in
        [(1e-4, 0.015, 0.0, LawForm::Pd), (3.2e-4, 0.035, 0.0, LawForm::Baseline), (2e-4, 0.03, 0.2, LawForm::Pd)]
    {
        let mut p = certify::scenario::sampled_problem(&s, law).unwrap();
        (p.alpha, p.beta, p.gamma) = (alpha, beta, gamma);
        assert!(p.verdict().unwrap().mean_square_stable);
        let e = steady_error(&p, h, SAMPLES).unwrap();
        assert!(e.deterministic);
        let sim = simulate_linear(&p, h, 3000);
        for f in 0..p.followers {
            assert!(
                (e.rms[f] - sim[f]).abs() < 1e-6 * sim[f],
                "({alpha}, {beta}, {gamma}) follower {}: {} vs {}",
                f + 1,
                e.rms[f],
                sim[f]
            );
        }
    }
}

#[test]
fn designed_gains_against_the_nonlinear_vehicles() {
    // The prediction of the linear sampled model (the steady error of the mean, here the
    // error itself: lossless TDMA) against formation::sim::run's steady_state_error
    // (RMS over the last 100 s) for the shipped and the designed gains. The designed
    // gains sit on the bound ρ = 0.95 per 20 s cycle: |e| decays only ≈ ×0.975 a cycle,
    // so the scenario's 1000 s do not reach the steady state (measured: 11.8–41.1 m
    // after 1000 s); the runs here last 4000 s.
    let s = scenario("paper-tdma-modem.toml");
    let h = helix(&s);
    let base = certify::scenario::sampled_problem(&s, LawForm::Pd).unwrap();
    let o = DesignOptions::new(Objective::SteadyError { helix: h, max_radius: 0.95 });
    let d = design(&base, &o).unwrap();
    assert!(d.verdict.mean_square_stable && d.verdict.radius <= 0.95 + 1e-12);
    let shipped = steady_error(&base, h, SAMPLES).unwrap();
    let designed = d.steady.clone().unwrap();
    assert!(designed.worst < shipped.worst);
    let mut nonlinear_worst = Vec::new();
    for (name, (alpha, beta, gamma), predicted) in [
        ("shipped", (base.alpha, base.beta, base.gamma), &shipped),
        ("designed", (d.alpha, d.beta, d.gamma), &designed),
    ] {
        let mut run = s.clone();
        (run.gains.alpha, run.gains.beta, run.gains.gamma) = (alpha, beta, gamma);
        run.run.duration = 4000.0;
        run.run.record_every = 200;
        let out = formation::sim::run(&run, ControlLaw::Pd, |_, _| {});
        assert!(out.diverged.is_none());
        let measured: Vec<f64> = out.metrics.followers.iter().map(|f| f.steady_state_error).collect();
        eprintln!(
            "{name} (α, β, γ) = ({alpha:.4e}, {beta:.4e}, {gamma:.4}): predicted {:?} m, nonlinear {:?} m",
            predicted.rms, measured
        );
        let saturated: Vec<f64> = out.metrics.followers.iter().map(|f| f.saturated_share).collect();
        eprintln!("{name}: share of steps saturated {saturated:?}");
        nonlinear_worst.push(measured.iter().cloned().fold(0.0, f64::max));
        if name == "shipped" {
            // Measured: within 0.01 % per follower.
            for (f, (p, m)) in predicted.rms.iter().zip(&measured).enumerate() {
                assert!((p - m).abs() < 0.01 * m, "{name} follower {}: predicted {p} m, nonlinear {m} m", f + 1);
            }
        }
    }
    // The designed gains' prediction is not met by the vehicles (measured 4.2–20.9 m
    // against 4.2–8.8 m predicted; docs §18.1 says so), but they do hold the formation
    // closer than the shipped ones.
    assert!(nonlinear_worst[1] < nonlinear_worst[0], "{nonlinear_worst:?}");
}

fn lmi_tool(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_lmi-tool")).args(args).output().unwrap()
}

fn scenario_path(name: &str) -> String {
    format!("{}/../../scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn lmi_tool_design_prints_stable_gains_as_data() {
    let tdma = scenario_path("paper-tdma-modem.toml");
    let out = lmi_tool(&["design", "--scenario", &tdma, "--law", "baseline", "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let d = &v["designed"];
    let rho = d["verdict"]["radius"].as_f64().unwrap();
    assert_eq!(d["verdict"]["mean_square_stable"], true);
    assert!(rho < v["shipped"]["verdict"]["radius"].as_f64().unwrap(), "{v}");
    assert!(d["evaluations"].as_u64().unwrap() <= 600);
    // The printed gains are the gains of that radius.
    let s = scenario("paper-tdma-modem.toml");
    let mut p = certify::scenario::sampled_problem(&s, LawForm::Baseline).unwrap();
    (p.alpha, p.beta) = (d["alpha"].as_f64().unwrap(), d["beta"].as_f64().unwrap());
    assert!((p.verdict().unwrap().radius - rho).abs() < 1e-12);
}

#[test]
fn lmi_tool_design_refuses_bad_input_in_one_line() {
    let tdma = scenario_path("paper-tdma-modem.toml");
    let paper = scenario_path("paper.toml");
    for (args, needle) in [
        (vec!["design", "--scenario", paper.as_str()], "not a modem channel"),
        (
            vec!["design", "--scenario", tdma.as_str(), "--objective", "steady-error", "--max-radius", "1.5"],
            "max_radius",
        ),
        (vec!["design", "--scenario", tdma.as_str(), "--grid", "1000"], "grid"),
        (vec!["design", "--scenario", tdma.as_str(), "--max-evaluations", "-3"], "max_evaluations"),
    ] {
        let out = lmi_tool(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains(needle), "{args:?}: {stderr}");
    }
}
