//! The sampled (modem) channel's verdict at scale and against loss, for
//! `scripts/bench-sampled.sh` (docs/certification.md §18):
//! - `sampled time`: wall time of one verdict, N = 4 (the shipped modem scenarios) and
//!   N = 16 (the tree-16 formation over the same modems);
//! - `sampled sweep OUT.csv OUT.svg`: ρ against the frame loss rate for the shipped
//!   gains over TDMA, i.i.d. and bursty losses, and the loss rate where ρ = 1;
//! - `sampled campaign SEEDS`: nonlinear runs (formation::sim::run) of a lossy TDMA
//!   scenario on SEEDS seeds, for gains on both sides of ρ = 1.
use std::path::Path;
use std::time::Instant;

use certify::sampled::LawForm;
use formation::control::ControlLaw;
use formation::modem::GilbertElliott;
use formation::scenario::Scenario;

fn scenario(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(name);
    formation::files::load_scenario(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn radius(s: &Scenario) -> f64 {
    certify::scenario::sampled_problem(s, LawForm::Pd)
        .expect("modem")
        .verdict()
        .unwrap_or_else(|e| panic!("{e}"))
        .radius
}

/// Frame loss rate ε per link: i.i.d. (GE with equal loss in both states) or bursts of
/// mean 2 frames (Gilbert: q = 0.5, p = qε/(1 − ε)).
fn with_loss(base: &Scenario, eps: f64, bursty: bool) -> Scenario {
    let mut s = base.clone();
    let mut m = s.modem().cloned().unwrap();
    m.loss = Some(if bursty {
        let q = 0.5;
        GilbertElliott { good_to_bad: (q * eps / (1.0 - eps)).min(1.0), bad_to_good: q, loss_good: 0.0, loss_bad: 1.0 }
    } else {
        GilbertElliott { good_to_bad: 0.5, bad_to_good: 0.5, loss_good: eps, loss_bad: eps }
    });
    s.channel_model = formation::scenario::ChannelModel::Modem(m);
    s
}

/// The modems of `from` over the formation of `to` (every vehicle in the TDMA order).
fn modems_over(to: &Scenario, from: &Scenario) -> Scenario {
    let mut s = to.clone();
    let mut m = from.modem().cloned().unwrap();
    m.order = (0..s.vehicles()).collect();
    s.channel_model = formation::scenario::ChannelModel::Modem(m);
    s.gains = from.gains;
    s
}

fn time(label: &str, s: &Scenario, reps: usize) {
    let p = certify::scenario::sampled_problem(s, LawForm::Pd).unwrap();
    let mut secs = Vec::new();
    let mut v = None;
    for _ in 0..reps {
        let t0 = Instant::now();
        // The arrival moments are part of the verdict's cost.
        let p2 = certify::scenario::sampled_problem(s, LawForm::Pd).unwrap();
        v = Some(p2.verdict().unwrap());
        secs.push(t0.elapsed().as_secs_f64());
    }
    secs.sort_by(f64::total_cmp);
    let v = v.unwrap();
    println!(
        "{label:<44} N = {:>2}: median {:.4} s (min {:.4}, max {:.4}, {reps} runs); ρ = {:.6}, {} pairs, largest operator {}",
        p.followers,
        secs[reps / 2],
        secs[0],
        secs[reps - 1],
        v.radius,
        v.pairs,
        v.largest_operator
    );
}

/// Bisection of the loss rate where ρ crosses 1 (ρ increasing in ε on [lo, hi]).
fn crossing(base: &Scenario, bursty: bool, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if radius(&with_loss(base, mid, bursty)) < 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// (label, colour, points (loss rate, ρ)) of one curve of the figure.
type Curve<'a> = (&'a str, &'a str, Vec<(f64, f64)>);

fn svg(curves: &[Curve], marks: &[(f64, &str)]) -> String {
    let (w, h, l, r, t, b) = (640.0, 420.0, 70.0, 20.0, 20.0, 50.0);
    let ymin = curves.iter().flat_map(|c| c.2.iter().map(|p| p.1)).fold(f64::INFINITY, f64::min).min(0.99);
    let ymax = curves.iter().flat_map(|c| c.2.iter().map(|p| p.1)).fold(0.0, f64::max).max(1.01);
    let (y0, y1) = ((ymin * 1000.0).floor() / 1000.0, (ymax * 1000.0).ceil() / 1000.0);
    let x = |v: f64| l + v * (w - l - r);
    let y = |v: f64| h - b - (v - y0) / (y1 - y0) * (h - t - b);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    s += &format!("<line x1=\"{l}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>\n", h - b, w - r, h - b);
    s += &format!("<line x1=\"{l}\" y1=\"{t}\" x2=\"{l}\" y2=\"{}\" stroke=\"black\"/>\n", h - b);
    for k in 0..=10 {
        let v = k as f64 / 10.0;
        s += &format!("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{v:.1}</text>\n", x(v), h - b + 16.0);
    }
    for k in 0..=5 {
        let v = y0 + (y1 - y0) * k as f64 / 5.0;
        s += &format!("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{v:.4}</text>\n", l - 4.0, y(v) + 4.0);
    }
    s += &format!(
        "<line x1=\"{l}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"gray\" stroke-dasharray=\"4 3\"/>\n<text x=\"{2}\" y=\"{3}\" fill=\"gray\">ρ = 1</text>\n",
        y(1.0),
        w - r,
        l + 6.0,
        y(1.0) - 4.0
    );
    s += &format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">frame loss rate per link</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">spectral radius ρ (per 20 s cycle)</text>\n",
        (l + w - r) / 2.0,
        h - 12.0,
        (t + h - b) / 2.0,
        (t + h - b) / 2.0
    );
    for (i, (name, colour, pts)) in curves.iter().enumerate() {
        let path: Vec<String> = pts.iter().map(|p| format!("{:.2},{:.2}", x(p.0), y(p.1))).collect();
        s += &format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>\n",
            path.join(" ")
        );
        s +=
            &format!("<text x=\"{}\" y=\"{}\" fill=\"{colour}\">{name}</text>\n", l + 10.0, t + 16.0 + 16.0 * i as f64);
    }
    for (v, colour) in marks {
        s += &format!(
            "<line x1=\"{0}\" y1=\"{t}\" x2=\"{0}\" y2=\"{1}\" stroke=\"{colour}\" stroke-dasharray=\"2 2\"/>\n<text x=\"{2}\" y=\"{3}\" fill=\"{colour}\">ε* = {v:.3}</text>\n",
            x(*v),
            h - b,
            x(*v) + 3.0,
            y(1.0) + 14.0
        );
    }
    s + "</svg>\n"
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let tdma = scenario("paper-tdma-modem.toml");
    let aloha = scenario("paper-aloha-modem.toml");
    match args.get(1).map(String::as_str) {
        Some("time") => {
            let reps = 7;
            time("TDMA lossless", &tdma, reps);
            time("TDMA, Gilbert–Elliott bursts (10 %, 2 frames)", &with_loss(&tdma, 0.1, true), reps);
            time("ALOHA + GE + SNR (paper-aloha-modem)", &aloha, reps);
            let tree = scenario("tree-16.toml");
            time("tree-16, TDMA lossless", &modems_over(&tree, &tdma), reps);
            time("tree-16, TDMA + GE bursts", &with_loss(&modems_over(&tree, &tdma), 0.1, true), reps);
            time("tree-16, ALOHA + GE + SNR", &modems_over(&tree, &aloha), 3);
        }
        Some("sweep") => {
            let (csv, out) = (&args[2], &args[3]);
            let mut rows = String::from("loss_rate,radius_iid,radius_bursty\n");
            let (mut iid, mut bursty) = (Vec::new(), Vec::new());
            for k in 0..=95 {
                let eps = k as f64 / 100.0;
                let ri = radius(&with_loss(&tdma, eps, false));
                let rb = if eps <= 0.66 { radius(&with_loss(&tdma, eps, true)) } else { f64::NAN };
                rows += &format!("{eps},{ri},{rb}\n");
                iid.push((eps, ri));
                if rb.is_finite() {
                    bursty.push((eps, rb));
                }
            }
            let first_above = |c: &[(f64, f64)]| c.iter().find(|p| p.1 >= 1.0).map(|p| p.0);
            let ci = first_above(&iid).map(|hi| crossing(&tdma, false, hi - 0.01, hi));
            let cb = first_above(&bursty).map(|hi| crossing(&tdma, true, hi - 0.01, hi));
            std::fs::write(csv, rows).unwrap();
            let mut marks = Vec::new();
            if let Some(c) = ci {
                marks.push((c, "#1f77b4"));
            }
            if let Some(c) = cb {
                marks.push((c, "#d62728"));
            }
            let curves = [
                ("i.i.d. losses (TDMA, α = 1e-4, β = 0.015)", "#1f77b4", iid.clone()),
                ("bursts of 2 frames (Gilbert–Elliott)", "#d62728", bursty.clone()),
            ];
            std::fs::write(out, svg(&curves, &marks)).unwrap();
            println!(
                "shipped gains α = {}, β = {}, γ = {} over TDMA (cycle 20 s):",
                tdma.gains.alpha, tdma.gains.beta, tdma.gains.gamma
            );
            println!("  ρ(ε = 0) = {:.6}", iid[0].1);
            println!("  i.i.d. losses: ρ = 1 at ε* = {}", ci.map_or("none below 0.95".into(), |c| format!("{c:.4}")));
            println!("  bursts of 2: ρ = 1 at ε* = {}", cb.map_or("none below 0.66".into(), |c| format!("{c:.4}")));
            let p = certify::scenario::sampled_problem(&aloha, LawForm::Pd).unwrap();
            println!(
                "  paper-aloha-modem (shipped gains): ρ = {:.6}; MAC+SNR pass per link {:?}",
                p.verdict().unwrap().radius,
                p.arrivals.pass.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>()
            );
        }
        Some("campaign") => {
            let seeds: u64 = args.get(2).and_then(|x| x.parse().ok()).unwrap_or(200);
            let mut base = with_loss(&tdma, 0.3, false);
            base.leader.path.radius *= 100.0;
            base.leader.path.angular_rate /= 100.0;
            let shift = base.leader.path.radius - base.leader.path.radius / 100.0;
            base.initial.north = [base.initial.north[0] + shift, base.initial.north[1] + shift];
            base.run.duration = 3000.0;
            base.run.record_every = 200;
            for (alpha, beta) in [(1e-4, 0.015), (2e-3, 0.02)] {
                let mut s = base.clone();
                (s.gains.alpha, s.gains.beta) = (alpha, beta);
                let rho = radius(&s);
                let t0 = Instant::now();
                let (mut diverged, mut shrank, mut worst) = (0, 0, 0.0f64);
                for seed in 1..=seeds {
                    s.run.seed = seed;
                    let out = formation::sim::run_with(
                        &s,
                        ControlLaw::Pd,
                        formation::sim::RunOptions { record: true, diverged_error: 1e4 },
                        |_, _| {},
                    );
                    let end = out.errors.iter().map(|e| *e.last().unwrap()).fold(0.0, f64::max);
                    let start = out.errors.iter().map(|e| e[0]).fold(0.0, f64::max);
                    if out.diverged.is_some() {
                        diverged += 1;
                    } else {
                        worst = worst.max(end);
                        if end < start {
                            shrank += 1;
                        }
                    }
                }
                println!(
                    "lossy TDMA (30 % i.i.d.), α = {alpha}, β = {beta}: ρ = {rho:.6}; {seeds} seeds × 3000 s: {diverged} diverged (error > 10⁴ m), {shrank} ended below their initial worst error, worst final error of the others {worst:.2} m ({:.1} s)",
                    t0.elapsed().as_secs_f64()
                );
            }
        }
        _ => eprintln!("usage: sampled time | sweep OUT.csv OUT.svg | campaign [SEEDS]"),
    }
}
