//! One certification of a generated formation, for `scripts/bench-lmi-scale.sh`
//! (docs/certification.md §14): prints wall time, verdict and peak memory of this
//! process. Usage: `scale N chain|tree|tdma full|cascade [markov|union]`.
use std::time::Instant;

use certify::problem::{mode_from_edges, sets, uniform_rates};
use certify::{certify, CertifyProblem, DelayRate, Gains, Method, Options, TopologyMode, Variant};

/// Links dealt round-robin to 4 modes (link `l` → mode `l mod 4`), as the generated
/// TDMA scenarios do.
fn round_robin(n: usize, links: &[(usize, usize)]) -> Vec<TopologyMode> {
    (0..4)
        .map(|m| {
            let e: Vec<(usize, usize)> =
                links.iter().enumerate().filter(|(l, _)| l % 4 == m).map(|(_, &e)| e).collect();
            mode_from_edges(n, &e)
        })
        .collect()
}

/// Peak resident memory of this process, MB (Linux `VmHWM`).
fn peak_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: scale N chain|tree|tdma full|cascade [markov|union]";
    let (Some(n), Some(kind), Some(method)) = (args.first(), args.get(1), args.get(2)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let n: usize = n.parse().expect("N");
    let modes = match kind.as_str() {
        "tdma" => sets::tdma(),
        "chain" => round_robin(n, &(0..n).map(|i| (i, i + 1)).collect::<Vec<_>>()),
        "tree" => round_robin(n, &(1..=n).map(|i| ((i - 1) / 2, i)).collect::<Vec<_>>()),
        _ => panic!("{usage}"),
    };
    let method = if method == "full" { Method::Full } else { Method::Cascade };
    let variant = if args.get(3).map(String::as_str) == Some("union") { Variant::FixedUnion } else { Variant::Markov };
    let p = CertifyProblem {
        rates: uniform_rates(4, 0.5),
        modes,
        gains: Gains::PAPER,
        h_d: 0.85,
        r: DelayRate::Bounded(0.8),
    };
    let t = Instant::now();
    let c = certify(&p, &Options { method, variant, ..Options::default() });
    let secs = t.elapsed().as_secs_f64();
    let verdict = match c {
        Ok(c) if c.is_certified() => format!("certified ({} unknowns)", c.size.0),
        Ok(c) => format!("not certified: {:?}", c.verdict),
        Err(e) => format!("refused: {e}"),
    };
    println!("N={n} {kind} {method:?} {variant:?}: {secs:.3} s, peak {:.0} MB, {verdict}", peak_mb());
}
