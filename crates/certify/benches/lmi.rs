//! `cargo bench -p formation-certify` (harness = false): wall-clock timing of
//! one certify call, max-delay, ranges and both in one call on the TDMA Markov set
//! (paper gains, h_d = 0.8, r = 0.8), release build, default (Jensen) form and lean
//! Clarabel settings; the same with Clarabel's default settings, and one certify in the
//! reciprocally convex form, for comparison (`BENCH_RC_MAX_DELAY=1`: also its max-delay). With `BENCH_EXPORT=file.json` it also
//! writes the system matrices for the CVXPY comparison
//! (`scripts/bench_lmi_cvxpy.py`, run by `scripts/bench-lmi.sh`).
#![allow(confusable_idents, mixed_script_confusables)]

use std::time::Instant;

use certify::functional::{Setup, Shape};
use certify::packing::tri_index;
use certify::problem::sets;
use certify::sweep::{analyze, default_threads, max_delay, ranges, AnalyzeSpec};
use certify::{certify, variant_system, DelayRate, LmiForm, Options, Variant};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::var("BENCH_QUICK").is_ok();
    let p = sets::paper_problem(sets::tdma());
    let o = Options { variant: Variant::Markov, ..Options::default() };
    if let Ok(path) = std::env::var("BENCH_EXPORT") {
        let sys = variant_system(&p, &o).expect("valid problem");
        let layout = Setup::new(&p, &sys, &o).layout();
        let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
            m.row_iter().map(|r| r.iter().copied().collect()).collect()
        };
        let r = match p.r {
            DelayRate::Bounded(r) => r,
            DelayRate::Unbounded => 1.0,
        };
        let j = serde_json::json!({
            "a": rows(&sys.a),
            "modes": sys.modes.iter().map(|(b, c)| serde_json::json!({"b": rows(b), "c": rows(c)})).collect::<Vec<_>>(),
            "rates": rows(&p.rates),
            "h": p.h_d,
            "r": r,
            "form": o.form,
            // The unknowns after symmetry tying (docs §6.1): per block, the solver column of
            // each entry, and the modes whose Φ_k is kept, so CVXPY models the same SDP.
            "blocks": layout.blocks.iter().map(|b| {
                let n = b.shape.n();
                let col = |i: usize, j: usize| match b.shape {
                    Shape::Sym(_) => layout.cols[b.offset + tri_index(i.min(j), i.max(j))],
                    Shape::Full(_) => layout.cols[b.offset + j * n + i],
                };
                serde_json::json!({"name": b.name, "n": n,
                    "cols": (0..n).map(|i| (0..n).map(|j| col(i, j)).collect::<Vec<_>>()).collect::<Vec<_>>()})
            }).collect::<Vec<_>>(),
            "n_cols": layout.n_scalars() - 1,
            "kept_modes": layout.lmis.iter().filter_map(|l| l.mode).collect::<Vec<_>>(),
        });
        std::fs::write(&path, j.to_string()).expect("write export");
    }
    let reps = if quick { 1 } else { 3 };
    let mut times = Vec::new();
    let mut margin = 0.0;
    let mut solve = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        let c = certify(&p, &o).expect("valid problem");
        times.push(t0.elapsed().as_secs_f64());
        solve.push(c.solve_time);
        margin = c.margin;
        assert!(c.is_certified(), "{:?}", c.verdict);
    }
    println!(
        "bench certify_markov_tdma_s {:.4} (clarabel solve {:.4}) margin {:.6e}",
        median(times),
        median(solve),
        margin
    );
    let od = Options { lean_solver: false, ..o };
    let mut times_d = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        assert!(certify(&p, &od).expect("valid problem").is_certified());
        times_d.push(t0.elapsed().as_secs_f64());
    }
    println!("bench certify_markov_tdma_clarabel_defaults_s {:.4}", median(times_d));
    // The previous formulation (reciprocally convex form, eq. (Φ), 28×28, no symmetry
    // reduction) on the same problem, same run.
    let orc = Options { form: LmiForm::ReciprocallyConvex, symmetry: false, ..o };
    let mut times_rc = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        let c = certify(&p, &orc).expect("valid problem");
        times_rc.push(t0.elapsed().as_secs_f64());
        assert!(c.is_certified(), "{:?}", c.verdict);
    }
    println!("bench certify_markov_tdma_rc_s {:.4} (reciprocally convex form)", median(times_rc));
    let threads = default_threads();
    let t0 = Instant::now();
    let m = max_delay(&p, &o, 0.01, 20.0, threads).expect("valid problem");
    let t_md = t0.elapsed().as_secs_f64();
    println!("bench max_delay_markov_tdma_s {:.3} h_d {:?} solves {}", t_md, m.h_d, m.solves);
    if std::env::var_os("BENCH_RC_MAX_DELAY").is_some() {
        let t0 = Instant::now();
        let m = max_delay(&p, &orc, 0.01, 20.0, threads).expect("valid problem");
        let t = t0.elapsed().as_secs_f64();
        println!("bench max_delay_markov_tdma_rc_s {:.3} h_d {:?} solves {}", t, m.h_d, m.solves);
    }
    if quick {
        return;
    }
    let t0 = Instant::now();
    let rs = ranges(&p, &o, 0.01, 64.0, threads).expect("valid problem");
    let t_r = t0.elapsed().as_secs_f64();
    for r in &rs {
        println!(
            "range {} nominal {} lower {:?} upper {:?} capped {} solves {}",
            r.gain.symbol(),
            r.nominal,
            r.lower,
            r.upper,
            r.upper_capped,
            r.solves
        );
    }
    println!("bench ranges_markov_tdma_s {:.3}", t_r);
    println!("bench max_delay_then_ranges_s {:.3}", t_md + t_r);
    // Both in one call (`lmi-tool ranges --max-delay`): one nominal solve for both.
    let t0 = Instant::now();
    let spec = AnalyzeSpec { delay: Some((0.01, 20.0)), rel_tol: 0.01, cap: 64.0 };
    let an = analyze(&p, &o, &spec, threads).expect("valid problem");
    let t_an = t0.elapsed().as_secs_f64();
    let md = an.max_delay.expect("delay searched");
    let n: usize = an.ranges.iter().map(|r| r.solves).sum::<usize>() + md.solves + 1;
    println!("bench max_delay_plus_ranges_s {:.3} (one call, {} solves, h_d {:?})", t_an, n, md.h_d);
    // The same with Clarabel's default settings (equilibration, iterative refinement).
    let od = Options { lean_solver: false, ..o };
    let t0 = Instant::now();
    let an_d = analyze(&p, &od, &spec, threads).expect("valid problem");
    let n_d: usize = an_d.ranges.iter().map(|r| r.solves).sum::<usize>() + an_d.max_delay.map_or(0, |m| m.solves) + 1;
    println!("bench max_delay_plus_ranges_clarabel_defaults_s {:.3} ({} solves)", t0.elapsed().as_secs_f64(), n_d);
}
