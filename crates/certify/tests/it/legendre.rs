//! The Bessel–Legendre hierarchy (docs §17) against the exact constant-delay margin on the
//! shipped topology sets: never above it, refused at 1.05×, monotone in the order.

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

/// Whether `spec` certifies the fixed `mode` at delay `h`.
fn certifies(mode: &TopologyMode, h: f64, r: f64, spec: LegendreSpec) -> bool {
    legendre::certify(&fixed(mode.clone(), h, DelayRate::Bounded(r)), &union_opts(), spec).unwrap().is_certified()
}

/// Constant delay, every set, orders 0 and 1 (2 and 3 are measured by scripts/bench-legendre.sh): refused at the exact margin and at 1.05× it,
/// and wherever an order certifies (half the margin), every higher order does too.
#[test]
fn constant_delay_hierarchy_is_sound_and_monotone_on_every_set() {
    for (name, mode) in union_sets() {
        let exact = delay_margin(&mode, Gains::PAPER, 4000).tau;
        let mut below = false;
        for order in 0..=1 {
            let spec = LegendreSpec { order, class: DelayClass::Constant };
            for f in [1.0, 1.05] {
                assert!(
                    !certifies(&mode, f * exact, 0.0, spec),
                    "{name} order {order}: certified at {f} × exact {exact}"
                );
            }
            let half = certifies(&mode, 0.5 * exact, 0.0, spec);
            println!("{name}: order {order}: half the exact margin {exact:.3} s certified: {half}");
            assert!(half || !below, "{name}: order {order} refuses what order {} certified", order - 1);
            below |= half;
        }
        assert!(below, "{name}: no order certifies half the exact margin");
    }
}

/// Time-varying delay with τ̇ ≤ r (r = 0 and 0.8), orders 0 and 1: refused at the exact
/// constant-delay margin (a constant delay is one of the delays covered) and at 1.05× it.
#[test]
fn varying_delay_hierarchy_is_sound() {
    for (name, mode) in union_sets().into_iter().filter(|(n, _)| ["tdma", "ring-4", "bichain-4"].contains(n)) {
        let exact = delay_margin(&mode, Gains::PAPER, 4000).tau;
        for r in [0.0, 0.8] {
            for order in 0..=1 {
                let spec = LegendreSpec { order, class: DelayClass::Varying };
                for f in [1.0, 1.05] {
                    assert!(
                        !certifies(&mode, f * exact, r, spec),
                        "{name} r {r} order {order}: certified at {f} × exact"
                    );
                }
            }
        }
    }
}

/// The search returns a certified point below the exact margin and a failing one above it
/// within the resolution (TDMA union, constant delay, order 1).
#[test]
fn max_delay_search_brackets_the_certified_boundary() {
    let mode = union_mode(&sets::tdma());
    let exact = delay_margin(&mode, Gains::PAPER, 4000).tau;
    let spec = LegendreSpec { order: 1, class: DelayClass::Constant };
    let m = legendre::max_delay(&fixed(mode.clone(), 0.8, DelayRate::Bounded(0.0)), &union_opts(), spec, 0.05, 20.0)
        .unwrap();
    let (h, f) = (m.h_d.unwrap(), m.first_failure.unwrap());
    println!("TDMA union, order 1, constant delay: {h:.3} s (first failure {f:.3} s) of exact {exact:.3} s");
    assert!(h < exact && f - h <= 0.05 && certifies(&mode, h, 0.0, spec) && !certifies(&mode, f, 0.0, spec));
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
    let e =
        legendre::certify(&p, &Options::default(), LegendreSpec { order: 99, class: DelayClass::Varying }).unwrap_err();
    assert!(e.to_string().contains("--order"), "{e}");
    let big = fixed(mode_from_edges(13, &chain(13)), 0.5, DelayRate::Bounded(0.0));
    assert!(legendre::certify(&big, &union_opts(), LegendreSpec { order: 0, class: DelayClass::Constant }).is_err());
}
