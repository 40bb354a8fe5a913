//! The Bessel–Legendre hierarchy (docs §16) against the exact constant-delay margin on the
//! shipped topology sets: never above it, refused at 1.05×, monotone in the order.
#![allow(confusable_idents, mixed_script_confusables)]

use certify::legendre::{self, DelayClass, LegendreSpec};
use certify::margin::delay_margin;
use certify::problem::{mode_from_edges, sets, uniform_rates, union_mode};
use certify::{CertifyProblem, DelayRate, Gains, Options, TopologyMode, Variant};

fn chain(n: usize) -> Vec<(usize, usize)> {
    (0..n).map(|i| (i, i + 1)).collect()
}

fn tree(n: usize, b: usize) -> Vec<(usize, usize)> {
    (1..=n).map(|i| ((i - 1) / b, i)).collect()
}

/// Leader → 1, then a cycle 1 → 2 → … → n → 1.
fn ring(n: usize) -> Vec<(usize, usize)> {
    let mut e = chain(n);
    e.push((n, 1));
    e
}

/// Leader → 1, links both ways between neighbours.
fn bidirectional_chain(n: usize) -> Vec<(usize, usize)> {
    let mut e = chain(n);
    e.extend((1..n).map(|i| (i + 1, i)));
    e
}

/// The fixed-union sets of the tests: (name, union mode).
pub fn union_sets() -> Vec<(&'static str, TopologyMode)> {
    vec![
        ("tdma", union_mode(&sets::tdma())),
        ("pairs", union_mode(&sets::pairs())),
        ("chain-4", mode_from_edges(4, &chain(4))),
        ("tree-6", mode_from_edges(6, &tree(6, 2))),
        ("ring-4", mode_from_edges(4, &ring(4))),
        ("bichain-4", mode_from_edges(4, &bidirectional_chain(4))),
    ]
}

fn fixed(mode: TopologyMode, h_d: f64, r: DelayRate) -> CertifyProblem {
    CertifyProblem { modes: vec![mode], rates: uniform_rates(1, 0.0), gains: Gains::PAPER, h_d, r }
}

fn union_opts() -> Options {
    Options { variant: Variant::FixedUnion, ..Options::default() }
}

/// Constant delay: for every set and order 0 … 2, the largest certified delay is below the
/// exact margin, 1.05× the margin is refused, and a higher order never certifies less.
#[test]
fn constant_delay_hierarchy_is_sound_and_monotone_on_every_set() {
    for (name, mode) in union_sets() {
        let exact = delay_margin(&mode, Gains::PAPER, 4000).tau;
        let mut prev: f64 = 0.0;
        for order in 0..=2 {
            let spec = LegendreSpec { order, class: DelayClass::Constant };
            let p = fixed(mode.clone(), 0.1, DelayRate::Bounded(0.0));
            let m = legendre::max_delay(&p, &union_opts(), spec, 0.005, 20.0).unwrap();
            let h = m.h_d.unwrap_or(0.0);
            println!("{name}: order {order}: {h:.3} s of exact {exact:.3} s ({:.3})", h / exact);
            assert!(h <= exact, "{name} order {order}: certified {h} above the exact margin {exact}");
            assert!(h >= prev - 0.006, "{name}: order {order} certifies {h} < order {} {prev}", order - 1);
            prev = prev.max(h);
            let beyond = legendre::certify(&fixed(mode.clone(), 1.05 * exact, DelayRate::Bounded(0.0)), &union_opts(), spec)
                .unwrap();
            assert!(!beyond.is_certified(), "{name} order {order}: certified at 1.05 × exact");
        }
    }
}

/// Time-varying delay with τ̇ ≤ r (r = 0 and 0.8): below the exact constant-delay margin
/// (a constant delay is one of the delays covered), refused at 1.05×, monotone in the order.
#[test]
fn varying_delay_hierarchy_is_sound_and_monotone() {
    for (name, mode) in union_sets().into_iter().filter(|(n, _)| ["tdma", "pairs", "ring-4"].contains(n)) {
        let exact = delay_margin(&mode, Gains::PAPER, 4000).tau;
        for r in [0.0, 0.8] {
            let mut prev: f64 = 0.0;
            for order in 0..=2 {
                let spec = LegendreSpec { order, class: DelayClass::Varying };
                let p = fixed(mode.clone(), 0.1, DelayRate::Bounded(r));
                let m = legendre::max_delay(&p, &union_opts(), spec, 0.005, 20.0).unwrap();
                let h = m.h_d.unwrap_or(0.0);
                println!("{name} r {r}: order {order}: {h:.3} s of exact {exact:.3} s ({:.3})", h / exact);
                assert!(h <= exact, "{name} r {r} order {order}: {h} above {exact}");
                assert!(h >= prev - 0.006, "{name} r {r}: order {order} {h} < {prev}");
                prev = prev.max(h);
                let q = fixed(mode.clone(), 1.05 * exact, DelayRate::Bounded(r));
                assert!(!legendre::certify(&q, &union_opts(), spec).unwrap().is_certified());
            }
        }
    }
}

/// The varying form contains the reciprocally convex form [Φ] of §4.3 (Ra = 0, P = diag(P, 0)):
/// wherever that certifies, order 0 and 1 certify too (TDMA union, r = 0.8).
#[test]
fn varying_form_certifies_wherever_the_reciprocally_convex_form_does() {
    let p = fixed(union_mode(&sets::tdma()), 1.1, DelayRate::Bounded(0.8));
    let rc = Options { form: certify::LmiForm::ReciprocallyConvex, ..union_opts() };
    assert!(certify::certify(&p, &rc).unwrap().is_certified());
    for order in 0..=1 {
        let c = legendre::certify(&p, &union_opts(), LegendreSpec { order, class: DelayClass::Varying }).unwrap();
        assert!(c.is_certified(), "order {order}: {:?}", c.verdict);
    }
}

/// Markov switching with mode-dependent P_k over the Legendre state: the paper scenario's
/// point (h_d = 0.8 s, τ̇ ≤ 0.8) is certified.
#[test]
fn markov_variant_certifies_the_paper_point() {
    let p = sets::paper_problem(sets::tdma());
    let c = legendre::certify(&p, &Options::default(), LegendreSpec { order: 1, class: DelayClass::Varying }).unwrap();
    assert!(c.is_certified(), "{:?}", c.verdict);
}

#[test]
fn bad_orders_and_sizes_are_refused_with_one_line() {
    let p = sets::paper_problem(sets::tdma());
    let e = legendre::certify(&p, &Options::default(), LegendreSpec { order: 99, class: DelayClass::Varying })
        .unwrap_err();
    assert!(e.to_string().contains("--order"), "{e}");
    let big = fixed(mode_from_edges(13, &chain(13)), 0.5, DelayRate::Bounded(0.0));
    assert!(legendre::certify(&big, &union_opts(), LegendreSpec { order: 0, class: DelayClass::Constant }).is_err());
}
