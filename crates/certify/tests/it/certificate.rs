//! Integration tests of the certificate (index):
//! - closed form: one pinned follower, LMI delay bound vs exact margin;
//! - soundness: certified h_d of fixed topologies never exceeds the exact margin;
//! - ⊗ I_2 lifting gives the same verdict (and margin / 2);
//! - the independent check rejects perturbed solutions; unfinished solves are
//!   never certified;
//! - the unbounded-rate neutral case is refused with a reason;
//! - max-delay and ranges in one pool agree with the separate searches;
//! - bad inputs give one-line errors;
//! - the CLI exit codes (0 certified, 1 not, 2 bad input).

use certify::functional::{Decision, Setup};
use certify::margin::{delay_margin, scalar_margin};
use certify::problem::{mode_from_edges, sets, uniform_rates, union_mode};
use certify::sweep::{analyze, max_delay, ranges, AnalyzeSpec};
use certify::*;
use nalgebra::DMatrix;

fn fixed(mode: TopologyMode, g: Gains, h: f64, r: DelayRate) -> CertifyProblem {
    CertifyProblem { modes: vec![mode], rates: DMatrix::zeros(1, 1), gains: g, h_d: h, r }
}

fn opts(v: Variant) -> Options {
    Options { variant: v, ..Options::default() }
}

#[test]
fn single_pinned_follower_below_exact_margin() {
    let md = mode_from_edges(1, &[(0, 1)]);
    let g = Gains { alpha: 0.5, beta: 1.0, gamma: 0.0 };
    let exact = scalar_margin(1.0, g);
    assert!((delay_margin(&md, g, 2000).tau - exact).abs() < 1e-6);
    let p = fixed(md, g, 0.1, DelayRate::Bounded(0.0));
    let m = max_delay(&p, &opts(Variant::FixedMode(0)), 0.02, 10.0, 2).unwrap();
    let h = m.h_d.expect("small delays are certified");
    assert!(h < exact, "certified {h} ≥ exact {exact}");
    assert!(h > 0.5 * exact, "certified {h} far below exact {exact}: conservatism regression");
}

#[test]
fn one_pool_search_agrees_with_the_separate_searches() {
    // One pinned follower (tiny SDP): every bound is certified, its first failure lies
    // within the resolution, and both ways bracket the same boundaries.
    let md = mode_from_edges(1, &[(0, 1)]);
    let g = Gains { alpha: 0.5, beta: 1.0, gamma: 0.1 };
    let p = fixed(md, g, 0.2, DelayRate::Bounded(0.5));
    let o = opts(Variant::FixedMode(0));
    let spec = AnalyzeSpec { delay: Some((0.01, 20.0)), rel_tol: 0.02, cap: 16.0 };
    let pooled = analyze(&p, &o, &spec, 2).unwrap();
    let alone = max_delay(&p, &o, 0.01, 20.0, 2).unwrap();
    let md_pool = pooled.max_delay.expect("delay searched");
    let (h1, h2) = (md_pool.h_d.unwrap(), alone.h_d.unwrap());
    assert!((h1 - h2).abs() <= 0.01 + 1e-12, "pooled {h1} vs alone {h2}");
    assert!(md_pool.first_failure.unwrap() - h1 <= 0.01 + 1e-12);
    let separate = ranges(&p, &o, 0.02, 16.0, 2).unwrap();
    for (a, b) in pooled.ranges.iter().zip(&separate) {
        let tol = 0.02 * a.nominal + 1e-9;
        let (lo_a, lo_b, up_a, up_b) = (a.lower.unwrap(), b.lower.unwrap(), a.upper.unwrap(), b.upper.unwrap());
        assert!(lo_a <= a.nominal && a.nominal <= up_a, "{a:?}");
        assert!((lo_a - lo_b).abs() <= tol, "{a:?} vs {b:?}");
        assert!((up_a - up_b).abs() <= tol || (a.upper_capped && b.upper_capped), "{a:?} vs {b:?}");
        // The bounds are certified points.
        for v in [lo_a, up_a] {
            let q = CertifyProblem { gains: a.gain.set(g, v), ..p.clone() };
            assert!(certify(&q, &o).unwrap().is_certified(), "{:?} = {v} not certified", a.gain);
        }
    }
}

#[test]
fn certified_delay_never_exceeds_exact_margin() {
    // Union graphs of both default sets (N = 4): no h ≥ τ* may be certified.
    for (md, g) in [(union_mode(&sets::tdma()), Gains::PAPER), (union_mode(&sets::pairs()), Gains::PAPER)] {
        let exact = delay_margin(&md, g, 4000).tau;
        assert!(exact.is_finite() && exact > 0.1, "{exact}");
        for f in [1.0, 1.1, 2.0] {
            let p = fixed(md.clone(), g, f * exact, DelayRate::Bounded(0.0));
            let c = certify(&p, &opts(Variant::FixedMode(0))).unwrap();
            assert!(!c.is_certified(), "h = {} ≥ τ* = {exact} certified", f * exact);
        }
    }
    // A non-commuting 2-follower graph (1→2, 2→1 loop, node 1 pinned): full bisection.
    let md = mode_from_edges(2, &[(0, 1), (1, 2), (2, 1)]);
    let g = Gains { alpha: 0.3, beta: 0.9, gamma: 0.2 };
    let l = &md.l1 * &md.l2 - &md.l2 * &md.l1;
    assert!(l.amax() > 0.0, "L1 and L2 must not commute for this case");
    let exact = delay_margin(&md, g, 4000).tau;
    for form in [LmiForm::Jensen, LmiForm::ReciprocallyConvex] {
        for r in [DelayRate::Bounded(0.0), DelayRate::Bounded(0.8)] {
            let p = fixed(md.clone(), g, 0.01, r);
            let o = Options { form, ..opts(Variant::FixedMode(0)) };
            let m = max_delay(&p, &o, 0.005, 20.0, 2).unwrap();
            let h = m.h_d.expect("small delays are certified");
            assert!(h <= exact, "{form:?} {r:?}: certified {h} > exact margin {exact}");
            let fail = m.first_failure.unwrap();
            assert!(fail > h && fail - h <= 0.005 + 1e-12, "{form:?} {r:?}: bracket [{h}, {fail}]");
        }
    }
}

/// The Jensen form (ΦJ) is the reciprocally convex form (Φ) restricted to `Q2 → 0`,
/// `X = 0` (docs §4.3): whatever it certifies, (Φ) certifies too.
#[test]
fn jensen_certified_implies_reciprocally_convex_certified() {
    let md = mode_from_edges(2, &[(0, 1), (1, 2), (2, 1)]);
    let g = Gains { alpha: 0.3, beta: 0.9, gamma: 0.2 };
    let mut n_ok = 0;
    for r in [0.0, 0.8] {
        for h in [0.01, 0.05, 0.3, 0.6] {
            let p = fixed(md.clone(), g, h, DelayRate::Bounded(r));
            let cert = |form| certify(&p, &Options { form, ..opts(Variant::FixedMode(0)) }).unwrap();
            let (j, rc) = (cert(LmiForm::Jensen), cert(LmiForm::ReciprocallyConvex));
            assert!(!j.is_certified() || rc.is_certified(), "h = {h}, r = {r}: {:?}", rc.verdict);
            n_ok += j.is_certified() as usize;
            assert_eq!((j.size.1, rc.size.1), (2 * 4 + 2, 3 * 4 + 2));
        }
    }
    assert!(n_ok >= 4, "the Jensen form certifies too little: {n_ok} of 8");
}

#[test]
fn kron_lifting_keeps_the_verdict() {
    let md = mode_from_edges(2, &[(0, 1), (1, 2)]);
    let g = Gains { alpha: 0.2, beta: 0.8, gamma: 0.1 };
    for h in [0.5, 6.0] {
        let p = fixed(md.clone(), g, h, DelayRate::Bounded(0.5));
        let c1 = certify(&p, &Options { channels: 1, ..opts(Variant::FixedMode(0)) }).unwrap();
        let c2 = certify(&p, &Options { channels: 2, ..opts(Variant::FixedMode(0)) }).unwrap();
        assert_eq!(c1.is_certified(), c2.is_certified(), "h = {h}");
        // Trace normalisation: the lifted optimum is the 1-channel one divided by 2.
        assert!(
            (c1.margin - 2.0 * c2.margin).abs() <= 1e-5 * c1.margin.abs().max(1e-6),
            "{} vs {}",
            c1.margin,
            c2.margin
        );
    }
}

#[test]
fn check_rejects_perturbed_solution() {
    let p = fixed(
        mode_from_edges(2, &[(0, 1), (1, 2)]),
        Gains { alpha: 0.2, beta: 0.8, gamma: 0.1 },
        0.5,
        DelayRate::Bounded(0.5),
    );
    let o = opts(Variant::FixedMode(0));
    let sys = variant_system(&p, &o).unwrap();
    let setup = Setup::new(&p, &sys, &o);
    let layout = setup.layout();
    let res = sdp::solve(&sdp::assemble(&layout), &o).unwrap();
    let good = Decision::from_x(&layout, &res.x);
    assert!(check::check(&setup, &layout, &good, 1e-7, 1e-9).passed);
    // 1. P → −P: λ_min(P) < 0.
    let mut bad = good.clone();
    bad.mats[layout.p[0]] *= -1.0;
    let rep = check::check(&setup, &layout, &bad, 1e-7, 1e-9);
    assert!(!rep.passed && rep.failure.unwrap().contains('P'));
    // 2. Q1 → Q1 + μI with μ ≫ ‖Φ‖: Φ's (1,1) block becomes indefinite.
    let mut bad = good.clone();
    let n = sys.dim();
    bad.mats[layout.q1.unwrap()] += DMatrix::<f64>::identity(n, n) * 10.0;
    let rep = check::check(&setup, &layout, &bad, 1e-7, 1e-9);
    assert!(!rep.passed && rep.max_eig_phi > 0.0);
}

#[test]
fn unfinished_solve_is_never_certified() {
    let p =
        fixed(mode_from_edges(1, &[(0, 1)]), Gains { alpha: 0.5, beta: 1.0, gamma: 0.0 }, 0.5, DelayRate::Bounded(0.0));
    let c = certify(&p, &Options { max_iter: 2, ..opts(Variant::FixedMode(0)) }).unwrap();
    assert_eq!(c.status, SolverStatus::MaxIterations);
    assert!(!c.is_certified());
    let c = certify(&p, &opts(Variant::FixedMode(0))).unwrap();
    assert!(c.is_certified(), "{:?}", c.verdict);
}

#[test]
fn unbounded_rate_refuses_neutral_term_but_certifies_pd_part() {
    let md = mode_from_edges(2, &[(0, 1), (1, 2)]);
    let mut p = fixed(md, Gains { alpha: 0.2, beta: 0.8, gamma: 0.1 }, 0.5, DelayRate::Unbounded);
    let c = certify(&p, &opts(Variant::FixedMode(0))).unwrap();
    assert_eq!(c.status, SolverStatus::NotRun);
    assert_eq!(c.verdict, RunVerdict::from(Reason::NeutralUnboundedRate));
    // A constant-delay acceleration term needs no rate bound (docs §5.1).
    let o = Options { neutral_constant_delay: true, ..opts(Variant::FixedMode(0)) };
    let c = certify(&p, &o).unwrap();
    assert!(c.is_certified(), "{:?}", c.verdict);
    assert!(c.check.unwrap().c_norm_s.unwrap() < 1.0);
    p.gains.gamma = 0.0;
    let c = certify(&p, &opts(Variant::FixedMode(0))).unwrap();
    assert!(c.is_certified(), "{:?}", c.verdict);
}

#[test]
fn common_p_is_infeasible_when_a_mode_has_no_spanning_tree() {
    // Each TDMA mode leaves followers uncontrolled: no common functional exists (docs §4.5).
    let c = certify(&sets::paper_problem(sets::tdma()), &opts(Variant::Common)).unwrap();
    assert!(!c.is_certified());
    assert!(c.margin <= 0.0);
}

#[test]
fn bad_inputs_are_one_line_errors() {
    let good = sets::paper_problem(sets::tdma());
    assert!(good.validate().is_ok());
    let err = |f: &dyn Fn(&mut CertifyProblem)| {
        let mut p = good.clone();
        f(&mut p);
        let e = certify(&p, &Options::default()).unwrap_err();
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "multi-line: {msg}");
        e
    };
    assert_eq!(err(&|p| p.modes = vec![mode_from_edges(4, &[(0, 1), (1, 2)]); 4]), CertifyError::NoSpanningTree);
    assert_eq!(err(&|p| p.r = DelayRate::Bounded(1.0)), CertifyError::BadDelayRate(1.0));
    assert!(matches!(err(&|p| p.r = DelayRate::Bounded(f64::NAN)), CertifyError::BadDelayRate(_)));
    assert_eq!(err(&|p| p.h_d = 0.0), CertifyError::BadDelayBound(0.0));
    assert_eq!(err(&|p| p.h_d = -1.0), CertifyError::BadDelayBound(-1.0));
    assert!(matches!(err(&|p| p.gains.alpha = f64::NAN), CertifyError::BadGain { name: "alpha", .. }));
    assert!(matches!(err(&|p| p.gains.gamma = -0.1), CertifyError::BadGain { name: "gamma", .. }));
    assert!(matches!(err(&|p| p.rates[(0, 0)] = -1.0), CertifyError::RatesRowSum { row: 0, .. }));
    assert!(matches!(
        err(&|p| {
            p.rates[(0, 1)] = -0.5;
            p.rates[(0, 0)] = -0.5;
        }),
        CertifyError::NegativeRate { from: 0, to: 1, .. }
    ));
    assert!(matches!(err(&|p| p.rates = uniform_rates(3, 0.5)), CertifyError::Dimension { .. }));
    assert!(matches!(err(&|p| p.modes[1].l1[(0, 1)] = 1.0), CertifyError::NotLaplacian { mode: 1, .. }));
    assert!(matches!(err(&|p| p.modes[0].l2[(0, 0)] = -1.0), CertifyError::NegativePinning { .. }));
    assert_eq!(err(&|p| p.modes.clear()), CertifyError::NoModes);
    let e = certify(&good, &opts(Variant::FixedMode(7))).unwrap_err();
    assert_eq!(e, CertifyError::NoSuchMode(7));
}

#[test]
fn problem_json_round_trip() {
    let p = sets::paper_problem(sets::pairs());
    let s = serde_json::to_string(&p).unwrap();
    assert!(s.contains("\"l1\":[[0.0,0.0,0.0,0.0],[-1.0,1.0,0.0,0.0]"), "{s}");
    let q: CertifyProblem = serde_json::from_str(&s).unwrap();
    assert_eq!(p, q);
}

mod cli {
    use certify::{Reason, RunVerdict};
    use std::process::Command;

    fn tool(args: &[&str]) -> (i32, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_lmi-tool")).args(args).output().unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr),
        )
    }

    #[test]
    fn exit_codes() {
        let (c, out) = tool(&["certify", "--set", "tdma", "--variant", "fixed-union", "--json"]);
        assert_eq!(c, 0, "{out}");
        assert!(out.contains("\"verdict\": \"certified\""), "{out}");
        let (c, out) = tool(&["certify", "--set", "tdma", "--variant", "common"]);
        assert_eq!(c, 1, "{out}");
        assert!(out.contains("NOT CERTIFIED (LMIs infeasible: best margin t* = "), "{out}");
        // The same refusal as data (docs §7.1): its kind and margin beside the line.
        let (c, out) = tool(&["certify", "--set", "tdma", "--variant", "common", "--json"]);
        assert_eq!(c, 1, "{out}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let verdict: RunVerdict = serde_json::from_value(v["verdict"].clone()).unwrap();
        let Some(Reason::Infeasible { margin }) = verdict.refusal().map(|r| r.reason.clone()) else { panic!("{out}") };
        assert!(margin <= 0.0 && margin == v["margin"].as_f64().unwrap(), "{out}");
        assert_eq!(v["verdict"]["kind"], "infeasible", "{out}");
        let (c, out) = tool(&["certify", "--r", "1.2"]);
        assert_eq!(c, 2, "{out}");
        assert_eq!(out.trim().lines().count(), 1, "{out}");
        let (c, _) = tool(&["certify", "--alpha", "nan"]);
        assert_eq!(c, 2);
        let (c, _) = tool(&["certify", "--variant", "sideways"]);
        assert_eq!(c, 2);
        let (c, _) = tool(&["frobnicate"]);
        assert_eq!(c, 2);
    }

    fn paper_toml() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")
    }

    /// `--scenario`: the paper scenario (TDMA Markov set, h_d = 0.8 + 0.05, r = 0.8) is certified.
    #[test]
    fn scenario_paper_is_certified() {
        let path = paper_toml();
        let (c, out) = tool(&["certify", "--scenario", path.to_str().unwrap(), "--law", "pd", "--json"]);
        assert_eq!(c, 0, "{out}");
        // Both phases of the run: the Markov switching, then the union held fixed.
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["certified"], true, "{out}");
        let phases = v["phases"].as_array().unwrap();
        assert_eq!(phases.len(), 2, "{out}");
        for (ph, (name, variant)) in phases.iter().zip([("switching", "markov"), ("union", "fixed_union")]) {
            assert_eq!((&ph["phase"], &ph["law"]), (&serde_json::json!(name), &serde_json::json!("pd")), "{out}");
            let c = &ph["certificate"];
            assert_eq!(c["variant"], variant, "{out}");
            assert_eq!(c["verdict"]["verdict"], "certified", "{out}");
            assert!((c["h_d"].as_f64().unwrap() - 0.85).abs() < 1e-12, "{out}");
            assert_eq!(c["r"]["bounded"].as_f64(), Some(0.8), "{out}");
        }
        // --variant certifies one condition, as one certificate.
        let (c, out) =
            tool(&["certify", "--scenario", path.to_str().unwrap(), "--law", "pd", "--variant", "markov", "--json"]);
        assert_eq!(c, 0, "{out}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(
            (&v["verdict"]["verdict"], &v["law"]),
            (&serde_json::json!("certified"), &serde_json::json!("pd")),
            "{out}"
        );
        // Without --law: each law the scenario runs (pd and baseline), each its own loop;
        // the baseline's without the γ term (γ = 0 in its certificate).
        let (_, out) = tool(&["certify", "--scenario", path.to_str().unwrap(), "--variant", "markov", "--json"]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let laws: Vec<_> = v["certificates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| (c["law"].clone(), c["gains"]["gamma"].clone()))
            .collect();
        assert_eq!(
            laws,
            [
                (serde_json::json!("pd"), serde_json::json!(0.0848)),
                (serde_json::json!("baseline"), serde_json::json!(0.0))
            ],
            "{out}"
        );
        // --gamma means nothing to the baseline: a one-line error.
        let (c, out) = tool(&["certify", "--scenario", path.to_str().unwrap(), "--law", "baseline", "--gamma", "0.1"]);
        assert_eq!(c, 2, "{out}");
        // --scenario and --set are exclusive.
        let (c, _) = tool(&["certify", "--scenario", path.to_str().unwrap(), "--set", "tdma"]);
        assert_eq!(c, 2);
    }

    /// A broken scenario gives the formation crate's one-line error, exit code 2.
    #[test]
    fn scenario_broken_is_a_one_line_error() {
        let dir = std::env::temp_dir().join(format!("lmi-tool-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vehicle = paper_toml().parent().unwrap().join("vehicles/paper-auv.toml");
        let text = std::fs::read_to_string(paper_toml()).unwrap().replace(
            "vehicle = \"vehicles/paper-auv.toml\"",
            &format!("vehicle = {:?}", vehicle.canonicalize().unwrap().display().to_string()),
        );
        assert!(text.contains("beta = 0.8375"));
        let broken = dir.join("broken.toml");
        std::fs::write(&broken, text.replace("beta = 0.8375", "beta = \"fast\"")).unwrap();
        let missing = dir.join("missing.toml");
        for (file, what) in
            [(&broken, "broken.toml: line 18: invalid type: string \"fast\""), (&missing, "cannot read")]
        {
            for cmd in ["certify", "max-delay", "ranges"] {
                let (c, out) = tool(&[cmd, "--scenario", file.to_str().unwrap()]);
                assert_eq!(c, 2, "{cmd}: {out}");
                assert_eq!(out.trim().lines().count(), 1, "{cmd}: {out}");
                assert!(out.starts_with("error: ") && out.contains(what), "{cmd}: {out}");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The assembled SDP rows (`b − A x`, unpacked with `smat`) equal `−Φ_k − tI`
/// computed by the direct formula, for an arbitrary decision vector.
#[test]
fn assembly_matches_direct_formula() {
    for (variant, r, nc, form) in [
        (Variant::Markov, DelayRate::Bounded(0.6), false, LmiForm::ReciprocallyConvex),
        (Variant::Common, DelayRate::Unbounded, false, LmiForm::ReciprocallyConvex),
        (Variant::FixedUnion, DelayRate::Bounded(0.3), false, LmiForm::ReciprocallyConvex),
        (Variant::Markov, DelayRate::Unbounded, true, LmiForm::ReciprocallyConvex),
        (Variant::Markov, DelayRate::Bounded(0.6), false, LmiForm::Jensen),
        (Variant::Common, DelayRate::Unbounded, false, LmiForm::Jensen),
        (Variant::FixedUnion, DelayRate::Bounded(0.3), false, LmiForm::Jensen),
        (Variant::Markov, DelayRate::Unbounded, true, LmiForm::Jensen),
    ] {
        let mut p = sets::paper_problem(sets::pairs());
        p.r = r;
        if r == DelayRate::Unbounded && !nc {
            p.gains.gamma = 0.0;
        }
        let o = opts(variant);
        let sys = variant_system(&p, &o).unwrap();
        let setup = Setup {
            sys: &sys,
            rates: &p.rates,
            h: 0.7,
            rate: p.r,
            variant,
            neutral_constant: nc,
            form,
            symmetry: true,
            neutral: sys.is_neutral(),
        };
        let layout = setup.layout();
        let data = sdp::assemble(&layout);
        let x: Vec<f64> = (0..data.n).map(|i| ((i * 7919 % 101) as f64 / 50.0) - 1.0).collect();
        let mut s = data.b.clone();
        for ((&i, &j), &v) in data.a_rows.iter().zip(&data.a_cols).zip(&data.a_vals) {
            s[i] -= v * x[j];
        }
        let dec = Decision::from_x(&layout, &x);
        let mut row = data.zero_rows;
        for (lmi, &dim) in layout.lmis.iter().zip(&data.psd_dims) {
            let len = dim * (dim + 1) / 2;
            let f = certify::packing::smat(&s[row..row + len]).unwrap();
            row += len;
            if let Some(k) = lmi.mode {
                let want = -dec.phi(&setup, &layout, k) - DMatrix::<f64>::identity(dim, dim) * dec.t;
                assert!(
                    (&f - &want).amax() < 1e-9 * want.amax().max(1.0),
                    "{variant:?} {form:?} LMI {k}: {}",
                    (&f - &want).amax()
                );
            }
        }
        assert_eq!(row, s.len());
    }
}

/// The symmetry reduction (docs §6.1) is exact: same verdict and margin as the full SDP,
/// and the independent check still rebuilds and tests every mode's Φ_k.
#[test]
fn symmetry_reduction_is_exact() {
    for (modes, h) in [(sets::tdma(), 0.8), (sets::pairs(), 0.3)] {
        let mut p = sets::paper_problem(modes);
        p.h_d = h;
        let o = opts(Variant::Markov);
        let sys = variant_system(&p, &o).unwrap();
        let auts = certify::functional::automorphisms(&sys, &p.rates);
        // Both default sets are symmetric under the reflection 1↔4, 2↔3 (modes 1↔3, 2↔4).
        assert_eq!(auts.len(), 2);
        assert!(auts.iter().any(|(_, s)| s == &vec![2, 3, 0, 1]), "{auts:?}");
        let full = certify(&p, &Options { symmetry: false, ..o }).unwrap();
        let red = certify(&p, &o).unwrap();
        assert_eq!((full.symmetry, red.symmetry), (1, 2));
        assert!(red.size.0 < full.size.0, "{:?} vs {:?}", red.size, full.size);
        assert_eq!(full.is_certified(), red.is_certified(), "h = {h}");
        assert!(
            (full.margin - red.margin).abs() <= 1e-3 * full.margin.abs() + 1e-9,
            "{} vs {}",
            full.margin,
            red.margin
        );
        let layout = Setup::new(&p, &sys, &o).layout();
        assert_eq!(layout.modes.len(), 4, "the check covers every mode");
        assert_eq!(layout.lmis.iter().filter(|l| l.mode.is_some()).count(), 2);
    }
    // A set without symmetry is left alone.
    let mut p = sets::paper_problem(sets::tdma());
    p.rates[(0, 1)] = 0.7;
    p.rates[(0, 0)] = -1.7;
    let c = certify(&p, &opts(Variant::Markov)).unwrap();
    assert_eq!(c.symmetry, 1);
}
