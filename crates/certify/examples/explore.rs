use certify::problem::sets;
use certify::*;
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(|s| s.as_str()).unwrap_or("one");
    if which == "one" {
        let p = sets::paper_problem(sets::tdma());
        let o = Options { variant: Variant::FixedUnion, ..Options::default() };
        let sys = variant_system(&p, &o).unwrap();
        let setup = functional::Setup { sys: &sys, rates: &p.rates, h: p.h_d, rate: p.r, variant: o.variant };
        let t = Instant::now();
        let layout = setup.layout();
        eprintln!("layout {:?}", t.elapsed());
        let data = sdp::assemble(&layout);
        eprintln!("assemble {:?} nnz {} m {} n {}", t.elapsed(), data.a_vals.len(), data.b.len(), data.n);
        let res = sdp::solve(&data, 200).unwrap();
        eprintln!("solve {:?} {:?} iters {} t={}", t.elapsed(), res.status, res.iterations, res.x[layout.t_index]);
        return;
    }
    for (name, modes) in [("tdma", sets::tdma()), ("pairs", sets::pairs())] {
        for variant in [Variant::Markov, Variant::Common, Variant::FixedUnion] {
            for r in [DelayRate::Bounded(0.8), DelayRate::Bounded(0.0), DelayRate::Unbounded] {
                let mut p = sets::paper_problem(modes.clone());
                p.r = r;
                let o = Options { variant, ..Options::default() };
                let c = certify(&p, &o).unwrap();
                println!("{name:6} {variant:?} {r:?}: {:?} margin {:.3e} status {} iters {} solve {:.3}s wall {:.3}s check {:?}",
                    c.verdict, c.margin, c.status, c.iterations, c.solve_time, c.wall_time, c.check.as_ref().map(|k| (k.max_eig_phi, k.min_eig_p, k.c_norm_s)));
            }
        }
    }
}
