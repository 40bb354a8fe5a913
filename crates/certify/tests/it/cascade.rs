//! The cascade certificate (docs §14) against the full LMI, the exact constant-delay
//! margin and its own proofs, for N = 4, 8, 16 (and 64 where it is cheap).

use certify::margin::{delay_margin, dense_delay_margin};
use certify::problem::{mode_from_edges, sets, uniform_rates, union_mode};
use certify::sweep::max_delay;
use certify::{certify, CertifyError, CertifyProblem, DelayRate, Gains, Method, Options, TopologyMode, Variant};

/// Links dealt round-robin to `k` modes (link `l` → mode `l mod k`), the layout of the
/// generated TDMA scenarios.
fn round_robin(n: usize, links: &[(usize, usize)], k: usize) -> Vec<TopologyMode> {
    (0..k)
        .map(|m| {
            let e: Vec<(usize, usize)> =
                links.iter().enumerate().filter(|(l, _)| l % k == m).map(|(_, &e)| e).collect();
            mode_from_edges(n, &e)
        })
        .collect()
}

fn chain(n: usize) -> Vec<(usize, usize)> {
    (0..n).map(|i| (i, i + 1)).collect()
}

fn tree(n: usize, b: usize) -> Vec<(usize, usize)> {
    (1..=n).map(|i| ((i - 1) / b, i)).collect()
}

fn problem(modes: Vec<TopologyMode>, h_d: f64, r: f64) -> CertifyProblem {
    let k = modes.len();
    CertifyProblem { modes, rates: uniform_rates(k, 0.5), gains: Gains::PAPER, h_d, r: DelayRate::Bounded(r) }
}

fn opts(method: Method, variant: Variant) -> Options {
    Options { method, variant, ..Options::default() }
}

#[test]
fn cascade_agrees_with_the_full_lmi_on_the_paper_set() {
    let p = sets::paper_problem(sets::tdma());
    for variant in [Variant::Markov, Variant::FixedUnion] {
        let full = max_delay(&p, &opts(Method::Full, variant), 0.01, 20.0, 2).unwrap();
        let cascade = max_delay(&p, &opts(Method::Cascade, variant), 0.01, 20.0, 2).unwrap();
        let (f, c) = (full.h_d.unwrap(), cascade.h_d.unwrap());
        println!("{variant:?}: full {f:.4} s, cascade {c:.4} s");
        // The cascade's matrices are a point of the full LMI's feasible set (in scaled
        // coordinates), so it can never certify more than the full LMI solved exactly;
        // measured equal to the resolution here.
        assert!((f - c).abs() <= 0.011, "{variant:?}: full {f} vs cascade {c}");
    }
}

#[test]
fn cascade_never_certifies_beyond_the_exact_margin_of_the_fixed_union() {
    for (name, n, links) in
        [("tdma-4", 4, vec![(0, 1), (1, 2), (0, 4), (4, 3)]), ("chain-8", 8, chain(8)), ("tree-16", 16, tree(16, 2))]
    {
        let modes = if n == 4 { sets::tdma() } else { round_robin(n, &links, 4) };
        let union = union_mode(&modes);
        let exact = delay_margin(&union, Gains::PAPER, 4000).tau;
        // The block-wise margin equals the dense sweep where the dense one is accurate
        // (N = 4; the chains' repeated eigenvalues spoil the dense sweep, margin.rs).
        if n == 4 {
            let dense = dense_delay_margin(&union, Gains::PAPER, 4000).tau;
            assert!((exact - dense).abs() < 1e-6, "{name}: {exact} vs {dense}");
        }
        for r in [0.0, 0.8] {
            let p = problem(modes.clone(), 0.1, r);
            let m = max_delay(&p, &opts(Method::Cascade, Variant::FixedUnion), 0.01, 20.0, 2).unwrap();
            let h = m.h_d.expect("small delays are certified");
            println!("{name} r = {r}: cascade {h:.3} s, exact union margin {exact:.3} s");
            assert!(h < exact, "{name} r = {r}: certified {h} ≥ exact margin {exact}");
            for f in [1.0, 1.05] {
                let q = CertifyProblem { h_d: f * exact, ..p.clone() };
                let c = certify(&q, &opts(Method::Cascade, Variant::FixedUnion)).unwrap();
                assert!(!c.is_certified(), "{name}: h = {} ≥ τ* certified", f * exact);
            }
        }
    }
}

#[test]
fn cascade_scales_and_reports_what_it_did() {
    for (n, links, depth) in [(8, chain(8), 8), (16, tree(16, 2), 4), (64, tree(64, 4), 3)] {
        let p = problem(round_robin(n, &links, 4), 0.85, 0.8);
        let c = certify(&p, &Options::default()).unwrap();
        assert_eq!(c.method, Method::Cascade, "auto takes the cascade above 4 followers");
        assert!(c.is_certified(), "N = {n}: {:?}", c.verdict);
        let k = c.cascade.unwrap();
        assert_eq!((k.blocks, k.largest_block, k.depth), (n, 1, depth), "N = {n}");
        assert!(k.distinct <= 8, "N = {n}: {} distinct blocks solved", k.distinct);
        let s = k.scaling.unwrap();
        assert!(s > 0.0 && s <= 0.1);
        // The check is the full LMI's: its report covers all N followers.
        assert!(c.check.unwrap().max_eig_phi < 0.0);
    }
}

#[test]
fn cascade_refuses_what_it_cannot_certify_with_the_reason() {
    // Too large a delay: the failing block is named.
    let p = problem(round_robin(8, &chain(8), 4), 3.0, 0.8);
    let c = certify(&p, &opts(Method::Cascade, Variant::Markov)).unwrap();
    assert!(!c.is_certified());
    assert!(c.cascade.as_ref().unwrap().failed_block.is_some());
    let certify::RunVerdict::NotCertified(why) = &c.verdict else { unreachable!() };
    assert_eq!(why.block, c.cascade.as_ref().unwrap().failed_block, "{why}");
    assert!(matches!(why.reason, certify::Reason::Infeasible { .. } | certify::Reason::SolverStatus { .. }), "{why}");
    assert!(why.to_string().starts_with("block of followers ["), "{why}");
    // A neutral term that is unstable in a block: refused like the full LMI refuses it.
    let strong = CertifyProblem { gains: Gains { gamma: 1.2, ..Gains::PAPER }, ..p.clone() };
    let c = certify(&CertifyProblem { h_d: 0.1, ..strong }, &opts(Method::Cascade, Variant::Markov)).unwrap();
    assert!(!c.is_certified() && c.neutral_radius >= 1.0, "{:?}", c.verdict);
    assert!(
        matches!(c.verdict.refusal().map(|r| &r.reason), Some(certify::Reason::NeutralUnstable { radius }) if *radius >= 1.0),
        "{:?}",
        c.verdict
    );
}

#[test]
fn large_cycles_and_full_lmi_sizes_are_one_line_errors() {
    // A ring of 16 is one strongly connected block: beyond the block limit.
    let mut ring = chain(16);
    ring.push((16, 1));
    let p = problem(round_robin(16, &ring, 4), 0.5, 0.8);
    let e = certify(&p, &opts(Method::Cascade, Variant::Markov)).unwrap_err();
    assert!(matches!(e, CertifyError::BlockTooLarge { size: 16, .. }), "{e}");
    assert!(!e.to_string().contains('\n') && e.to_string().contains("break the cycle"), "{e}");
    let p = problem(round_robin(16, &chain(16), 4), 0.5, 0.8);
    let e = certify(&p, &opts(Method::Full, Variant::Markov)).unwrap_err();
    assert!(matches!(e, CertifyError::FullTooLarge { followers: 16, max: 12 }), "{e}");
    assert!(e.to_string().contains("--method cascade"), "{e}");
    let e = certify(&p, &Options { channels: 2, ..opts(Method::Cascade, Variant::Markov) }).unwrap_err();
    assert_eq!(e, CertifyError::CascadeChannels);
}

#[test]
fn small_cycles_inside_a_larger_formation_are_certified_as_blocks() {
    // Followers 2 ↔ 3 talk both ways (one block of two) inside a chain of 6.
    let mut links = chain(6);
    links.push((3, 2));
    let p = problem(round_robin(6, &links, 4), 0.2, 0.4);
    let c = certify(&p, &opts(Method::Cascade, Variant::Markov)).unwrap();
    let k = c.cascade.clone().unwrap();
    assert_eq!((k.blocks, k.largest_block), (5, 2));
    let full = certify(&p, &opts(Method::Full, Variant::Markov)).unwrap();
    println!("cascade {:?} / full {:?}", c.verdict, full.verdict);
    assert!(c.is_certified() && full.is_certified(), "{:?} / {:?}", c.verdict, full.verdict);
}

#[test]
fn cascade_proofs_verify_and_refuse_a_bad_scaling() {
    let p = problem(round_robin(16, &tree(16, 2), 4), 0.85, 0.8);
    let o = Options::default();
    let (c, proof) = certify::proof::certify_with_proof(&p, &o, formation::control::ControlLaw::Pd).unwrap();
    assert!(c.is_certified());
    let proof = proof.unwrap();
    let s = proof.cascade_scaling.expect("a cascade proof says its scaling");
    let v = certify::proof::verify(&p, &o, formation::control::ControlLaw::Pd, p.gains, &proof).unwrap();
    assert!(v.report.max_eig_phi < 0.0);
    for bad in [0.0, -0.1, 2.0, f64::NAN, f64::INFINITY] {
        let forged = certify::proof::Proof { cascade_scaling: Some(bad), ..proof.clone() };
        let e = certify::proof::verify(&p, &o, formation::control::ControlLaw::Pd, p.gains, &forged).unwrap_err();
        assert!(matches!(e, certify::proof::ProofError::BadScaling(_)), "s = {bad}: {e}");
    }
    // Without the scaling the same matrices are read in unscaled coordinates: refused.
    let unscaled = certify::proof::Proof { cascade_scaling: None, ..proof.clone() };
    assert!(certify::proof::verify(&p, &o, formation::control::ControlLaw::Pd, p.gains, &unscaled).is_err());
    // Another delay bound: refused (metadata), and the genuine proof for h_d relabelled
    // fails on the verifier's problem.
    let other = CertifyProblem { h_d: 2.5, ..p.clone() };
    assert!(certify::proof::verify(&other, &o, formation::control::ControlLaw::Pd, p.gains, &proof).is_err());
    assert!(s <= 0.1);
}
