//! `lmi-tool`: certify / max-delay / ranges / exact-margin on the command line.
//!
//! Thin: parse → validate → run → map to `ExitCode` (0 certified, 1 not
//! certified, 2 bad input, printed as one line `error: …` on stderr). The problem comes
//! from `--scenario FILE.toml` (`certify::scenario`), `--problem FILE.json` or `--set`. `--json` prints one JSON document for scripts.
#![allow(confusable_idents, mixed_script_confusables)]

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use certify::margin::delay_margin;
use certify::problem::{sets, uniform_rates, union_mode};
use certify::sweep::{self, GainRange};
use certify::{certify, Certificate, CertifyError, CertifyProblem, DelayRate, KktSolver, LmiForm, Options, Variant};
use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(
    name = "lmi-tool",
    version,
    about = "LMI delay certificate for leader-follower AUV formations (docs/certification.md)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Certify the given gains / delay bound: certified or not, margin, solver status.
    Certify(Common),
    /// Largest certified h_d (bisection to --resolution s) for the given gains and r.
    MaxDelay {
        #[command(flatten)]
        c: Common,
        #[arg(long, default_value_t = 0.01)]
        resolution: f64,
        #[arg(long, default_value_t = 20.0)]
        h_max: f64,
    },
    /// Certified interval of each gain (others fixed) and an (alpha, beta) map at fixed gamma.
    Ranges {
        #[command(flatten)]
        c: Common,
        /// Relative resolution of each bound.
        #[arg(long, default_value_t = 0.01)]
        rel_tol: f64,
        /// Also the largest certified h_d (to 0.01 s), from the same nominal solve.
        #[arg(long)]
        max_delay: bool,
        /// Write the (alpha, beta) region map as CSV to this file.
        #[arg(long)]
        region_csv: Option<PathBuf>,
        /// Grid points per axis of the region map.
        #[arg(long, default_value_t = 21)]
        grid: usize,
        /// alpha axis "lo,hi" of the map (default: 0 .. 1.5 × certified upper bound).
        #[arg(long)]
        alpha_axis: Option<String>,
        /// beta axis "lo,hi" of the map (default: 0 .. 1.5 × certified upper bound).
        #[arg(long)]
        beta_axis: Option<String>,
    },
    /// Exact constant-delay margin of the fixed union topology (frequency sweep).
    ExactMargin(Common),
}

#[derive(Clone, Copy, ValueEnum)]
enum SetName {
    /// G1={0→1}, G2={1→2}, G3={0→4}, G4={4→3}.
    Tdma,
    /// G1={0→1,1→2}, G2={2→3,3→4}, G3={0→4,4→3}, G4={3→2,2→1}.
    Pairs,
}

#[derive(Args)]
struct Common {
    /// Problem JSON (modes, rates, gains, h_d, r); flags below override it.
    #[arg(long, conflicts_with_all = ["set", "scenario"])]
    problem: Option<PathBuf>,
    /// Scenario file (TOML, as for formation-sim): modes and Λ, gains, h_d = τ_max + T,
    /// r = max|τ̇| (unbounded if ≥ 1); flags below override it.
    #[arg(long, conflicts_with = "set")]
    scenario: Option<PathBuf>,
    /// Built-in topology set (default tdma) with the paper's gains, h_d = 0.8, r = 0.8.
    #[arg(long, value_enum)]
    set: Option<SetName>,
    /// markov | common | fixed-union | fixed-mode:K (K 0-based).
    #[arg(long, default_value = "markov")]
    variant: String,
    #[arg(long)]
    alpha: Option<f64>,
    #[arg(long)]
    beta: Option<f64>,
    #[arg(long)]
    gamma: Option<f64>,
    /// Delay upper bound h_d, s.
    #[arg(long)]
    h_d: Option<f64>,
    /// Delay-rate bound r (τ̇ ≤ r < 1).
    #[arg(long, conflicts_with = "unbounded")]
    r: Option<f64>,
    /// No bound on τ̇ (sampled channel, sawtooth delay).
    #[arg(long)]
    unbounded: bool,
    /// Uniform transition rate between modes, 1/s (replaces Λ).
    #[arg(long)]
    rate: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// KKT solver of Clarabel.
    #[arg(long, value_enum, default_value_t = Kkt::Faer)]
    kkt: Kkt,
    /// Print Clarabel's iteration log (to stdout).
    #[arg(long)]
    verbose: bool,
    /// The acceleration term is delivered with a constant delay (playout
    /// buffer) while positions/velocities keep τ(t) (docs §5.1).
    #[arg(long)]
    neutral_constant_delay: bool,
    /// Disable Clarabel's chordal decomposition.
    #[arg(long)]
    no_chordal: bool,
    /// Bound of the integral term (docs §4.3): jensen (smaller LMI) or rc
    /// (reciprocally convex, the larger and less conservative form).
    #[arg(long, value_enum, default_value_t = Form::Jensen)]
    form: Form,
    /// Do not reduce the SDP by the symmetries of the mode set (docs §6.1).
    #[arg(long)]
    no_symmetry: bool,
    /// Clarabel with its default equilibration and iterative refinement (off by
    /// default: on these SDPs they only cost time, docs §11).
    #[arg(long)]
    clarabel_defaults: bool,
    /// Clarabel's gap / feasibility tolerance.
    #[arg(long, default_value_t = 1e-8)]
    tol: f64,
    /// Threads of the KKT factorisation of one solve (0 = Clarabel's choice; 1 is
    /// faster for these small systems, docs §11).
    #[arg(long, default_value_t = 1)]
    kkt_threads: u32,
}

#[derive(Clone, Copy, ValueEnum)]
enum Form {
    Jensen,
    Rc,
}

#[derive(Clone, Copy, ValueEnum)]
enum Kkt {
    Faer,
    Qdldl,
}

/// Input errors map to exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

fn parse_variant(s: &str) -> Result<Variant, BadInput> {
    Ok(match s {
        "markov" => Variant::Markov,
        "common" => Variant::Common,
        "fixed-union" => Variant::FixedUnion,
        _ => match s.strip_prefix("fixed-mode:").and_then(|k| k.parse().ok()) {
            Some(k) => Variant::FixedMode(k),
            None => {
                return Err(BadInput(format!("unknown variant {s:?}: use markov, common, fixed-union or fixed-mode:K")))
            }
        },
    })
}

impl Common {
    fn problem(&self) -> Result<(CertifyProblem, Options)> {
        let mut scenario = None;
        let mut p = match (&self.problem, &self.scenario) {
            (_, Some(path)) => {
                let (s, p) = certify::scenario::load(path).map_err(|e| BadInput(e.to_string()))?;
                scenario = Some(s);
                p
            }
            (Some(path), None) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))
                    .map_err(|e| BadInput(format!("{e:#}")))?;
                serde_json::from_str(&text).map_err(|e| BadInput(format!("{}: {e}", path.display())))?
            }
            (None, None) => sets::paper_problem(match self.set.unwrap_or(SetName::Tdma) {
                SetName::Tdma => sets::tdma(),
                SetName::Pairs => sets::pairs(),
            }),
        };
        if let Some(v) = self.alpha {
            p.gains.alpha = v;
        }
        if let Some(v) = self.beta {
            p.gains.beta = v;
        }
        if let Some(v) = self.gamma {
            p.gains.gamma = v;
        }
        if let Some(v) = self.h_d {
            p.h_d = v;
        }
        if let Some(v) = self.r {
            p.r = DelayRate::Bounded(v);
        }
        if self.unbounded {
            p.r = DelayRate::Unbounded;
        }
        if let Some(q) = self.rate {
            if !(q.is_finite() && q >= 0.0) {
                return Err(BadInput(format!("--rate {q} must be finite and ≥ 0")).into());
            }
            p.rates = uniform_rates(p.modes.len(), q);
        }
        let kkt = match self.kkt {
            Kkt::Faer => KktSolver::Faer,
            Kkt::Qdldl => KktSolver::Qdldl,
        };
        let o = Options {
            variant: parse_variant(&self.variant)?,
            kkt,
            verbose: self.verbose,
            chordal: !self.no_chordal,
            neutral_constant_delay: self.neutral_constant_delay,
            form: match self.form {
                Form::Jensen => LmiForm::Jensen,
                Form::Rc => LmiForm::ReciprocallyConvex,
            },
            tol: self.tol,
            symmetry: !self.no_symmetry,
            lean_solver: !self.clarabel_defaults,
            solver_threads: self.kkt_threads,
            ..Options::default()
        };
        let o = match &scenario {
            Some(s) => certify::scenario::options(s, o),
            None => o,
        };
        if !(self.tol.is_finite() && self.tol > 0.0 && self.tol < 1e-2) {
            return Err(BadInput(format!("--tol {} must be in (0, 0.01)", self.tol)).into());
        }
        p.validate().map_err(|e| BadInput(e.to_string()))?;
        Ok((p, o))
    }
}

fn rate_str(r: DelayRate) -> String {
    match r {
        DelayRate::Bounded(r) => format!("τ̇ ≤ {r}"),
        DelayRate::Unbounded => "τ̇ unbounded".into(),
    }
}

fn print_certificate(c: &Certificate) {
    let verdict = match &c.verdict {
        certify::Verdict::Certified => "CERTIFIED".to_string(),
        certify::Verdict::NotCertified(why) => format!("NOT CERTIFIED ({why})"),
    };
    println!("variant        {:?}", c.variant);
    println!("gains          α = {}, β = {}, γ = {}", c.gains.alpha, c.gains.beta, c.gains.gamma);
    println!("delay          0 ≤ τ ≤ {} s, {}", c.h_d, rate_str(c.r));
    if c.acceleration_constant_delay {
        println!("acceleration   on a constant delay (playout, docs §5.1)");
    }
    println!("verdict        {verdict}");
    println!("margin t*      {:.4e}", c.margin);
    println!(
        "solver         {} in {} iterations, {:.1} ms (call {:.1} ms)",
        c.status,
        c.iterations,
        c.solve_time * 1e3,
        c.wall_time * 1e3
    );
    if let Some(k) = &c.check {
        println!(
            "check          max λ(Φ) = {:.3e} (≤ {:.1e}), min λ(P) = {:.3e}, min λ(PSD) = {:.3e}{}",
            k.max_eig_phi,
            k.lmi_threshold,
            k.min_eig_p,
            k.min_eig_psd,
            k.c_norm_s.map_or(String::new(), |v| format!(", ‖C‖_S = {v:.3}"))
        );
    }
    println!("neutral ρ(C)   {:.4}", c.neutral_radius);
    println!(
        "size           {} unknowns, LMI {}×{} ({:?} form, symmetry group of order {})",
        c.size.0, c.size.1, c.size.1, c.form, c.symmetry
    );
}

fn run(cli: Cli) -> Result<ExitCode> {
    let threads = sweep::default_threads();
    match cli.cmd {
        Cmd::Certify(c) => {
            let (p, o) = c.problem()?;
            let cert = certify(&p, &o)?;
            if c.json {
                println!("{}", serde_json::to_string_pretty(&cert)?);
            } else {
                print_certificate(&cert);
            }
            Ok(if cert.is_certified() { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::MaxDelay { c, resolution, h_max } => {
            if !(resolution > 0.0 && h_max > resolution) {
                return Err(BadInput("--resolution must be > 0 and < --h-max".into()).into());
            }
            let (p, o) = c.problem()?;
            let t0 = std::time::Instant::now();
            let m = sweep::max_delay(&p, &o, resolution, h_max, threads)?;
            let secs = t0.elapsed().as_secs_f64();
            if c.json {
                println!(
                    "{}",
                    serde_json::json!({"max_delay": m, "variant": o.variant, "gains": p.gains, "r": p.r, "seconds": secs})
                );
            } else {
                println!(
                    "variant {:?}, {}, α = {}, β = {}, γ = {}",
                    o.variant,
                    rate_str(p.r),
                    p.gains.alpha,
                    p.gains.beta,
                    p.gains.gamma
                );
                match m.h_d {
                    Some(h) => println!(
                        "max certified h_d = {h:.3} s (first failure {:?}), {} solves, {secs:.2} s",
                        m.first_failure, m.solves
                    ),
                    None => println!("not certified even for h_d = {resolution} s ({secs:.2} s)"),
                }
            }
            Ok(if m.h_d.is_some() { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::Ranges { c, rel_tol, max_delay, region_csv, grid, alpha_axis, beta_axis } => {
            let (p, o) = c.problem()?;
            let t0 = std::time::Instant::now();
            let spec = sweep::AnalyzeSpec { delay: max_delay.then_some((0.01, 20.0)), rel_tol, cap: 64.0 };
            let sweep::Analysis { max_delay, ranges: rs } = sweep::analyze(&p, &o, &spec, threads)?;
            let t_ranges = t0.elapsed().as_secs_f64();
            let mut region = None;
            if let Some(path) = &region_csv {
                let axis = |s: &Option<String>, r: &GainRange| -> Result<(f64, f64)> {
                    match s {
                        Some(s) => {
                            let v: Vec<f64> = s
                                .split(',')
                                .map(|x| x.trim().parse::<f64>())
                                .collect::<Result<_, _>>()
                                .map_err(|_| BadInput(format!("axis {s:?}: use lo,hi")))?;
                            if v.len() != 2 || !(v[0] >= 0.0 && v[1] > v[0]) {
                                return Err(BadInput(format!("axis {s:?}: need 0 ≤ lo < hi")).into());
                            }
                            Ok((v[0], v[1]))
                        }
                        None => Ok((0.0, 1.5 * r.upper.unwrap_or(2.0 * r.nominal))),
                    }
                };
                let (a0, a1) = axis(&alpha_axis, &rs[0])?;
                let (b0, b1) = axis(&beta_axis, &rs[1])?;
                let pts = sweep::region(&p, &o, (a0, a1, grid), (b0, b1, grid), threads)?;
                std::fs::write(path, sweep::region_csv(&pts)).with_context(|| format!("writing {}", path.display()))?;
                region = Some((path.clone(), pts.iter().filter(|x| x.certified).count(), pts.len()));
            }
            let secs = t0.elapsed().as_secs_f64();
            let nominal_ok = rs.iter().all(|r| r.lower.is_some());
            if c.json {
                println!(
                    "{}",
                    serde_json::json!({"ranges": rs, "max_delay": max_delay, "variant": o.variant, "gains": p.gains, "h_d": p.h_d, "r": p.r,
                    "seconds_ranges": t_ranges, "seconds_total": secs,
                    "region_csv": region.as_ref().map(|r| r.0.display().to_string())})
                );
            } else {
                println!("variant {:?}, h_d = {} s, {}", o.variant, p.h_d, rate_str(p.r));
                println!("{:<6} {:>10} {:>12} {:>12}", "gain", "nominal", "lower", "upper");
                for r in &rs {
                    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                    println!(
                        "{:<6} {:>10} {:>12} {:>12}{}",
                        r.gain.symbol(),
                        r.nominal,
                        f(r.lower),
                        f(r.upper),
                        if r.upper_capped { " (cap)" } else { "" }
                    );
                }
                if !nominal_ok {
                    println!("nominal gains not certified: no intervals");
                }
                match &max_delay {
                    Some(sweep::MaxDelay { h_d: Some(h), first_failure, .. }) => {
                        println!("max certified h_d = {h:.3} s (first failure {first_failure:?})")
                    }
                    Some(_) => println!("not certified even for h_d = 0.01 s"),
                    None => {}
                }
                let what = if max_delay.is_some() { "max-delay + ranges" } else { "ranges" };
                println!("{what} in {t_ranges:.2} s");
                if let Some((path, n_ok, n)) = &region {
                    println!(
                        "region map: {n_ok}/{n} points certified, written to {} ({secs:.2} s total)",
                        path.display()
                    );
                }
            }
            Ok(if nominal_ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::ExactMargin(c) => {
            let (p, _) = c.problem()?;
            let u = union_mode(&p.modes);
            let m = delay_margin(&u, p.gains, 4000);
            if c.json {
                println!("{}", serde_json::to_string(&m)?);
            } else {
                println!("fixed union topology, constant delay: exact delay margin τ* = {:.4} s at ω = {:.4} rad/s (stable at τ=0: {})", m.tau, m.omega, m.stable_at_zero);
            }
            Ok(if m.stable_at_zero && m.tau > p.h_d { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
    }
}

/// Gives SIGPIPE back its default disposition, which Rust's runtime sets to "ignore":
/// then output piped into a reader that closes early (`| head -1`) ends the tool
/// quietly by the signal, as for any Unix filter, instead of a panic in `println!`.
/// `signal(2)` is declared here because this crate does not depend on `libc`; SIGPIPE
/// is 13 and SIG_DFL 0 on Linux and macOS (elsewhere the runtime's default stays).
fn restore_default_sigpipe() {
    #[cfg(any(target_os = "linux", target_os = "macos"))]
    {
        extern "C" {
            fn signal(signum: std::ffi::c_int, handler: usize) -> usize;
        }
        const SIGPIPE: std::ffi::c_int = 13;
        const SIG_DFL: usize = 0;
        // SAFETY: called first thing in main, before any thread exists; SIG_DFL is a
        // valid disposition for SIGPIPE.
        unsafe {
            signal(SIGPIPE, SIG_DFL);
        }
    }
}

fn main() -> ExitCode {
    restore_default_sigpipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            // --help / --version print to stdout and are not errors.
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            let bad = e.downcast_ref::<BadInput>().is_some()
                || e.downcast_ref::<CertifyError>().is_some_and(|c| !matches!(c, CertifyError::Solver(_)));
            eprintln!("error: {e:#}");
            if bad {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
