//! `lmi-tool`: certify / max-delay / ranges / exact-margin on the command line.
//!
//! Thin: parse → validate → run → map to `ExitCode` (0 certified, 1 not
//! certified, 2 bad input, printed as one line `error: …` on stderr). The problem comes
//! from `--scenario FILE.toml` (`certify::scenario`), `--problem FILE.json` or `--set`. `--json` prints one JSON document for scripts.
#![allow(confusable_idents, mixed_script_confusables)]

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use certify::legendre::{self, DelayClass, LegendreCertificate, LegendreSpec};
use certify::margin::delay_margin;
use certify::problem::{sets, uniform_rates, union_mode};
use certify::sweep::{self, GainRange};
use certify::{
    certify, Certificate, CertifyError, CertifyProblem, DelayRate, KktSolver, LmiForm, Method, Options, Variant,
};
use clap::{Args, Parser, Subcommand, ValueEnum};
use formation::control::ControlLaw;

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
        /// Resolution of the search, s (≥ 1e-4).
        #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
        resolution: f64,
        /// Largest h_d tried, s (≤ 1000).
        #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
        h_max: f64,
    },
    /// Certified interval of each gain (others fixed) and an (alpha, beta) map at fixed gamma.
    Ranges {
        #[command(flatten)]
        c: Common,
        /// Relative resolution of each bound (1e-4 … 0.5).
        #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
        rel_tol: f64,
        /// Also the largest certified h_d (to 0.01 s), from the same nominal solve.
        #[arg(long)]
        max_delay: bool,
        /// Write the (alpha, beta) region map as CSV to this file.
        #[arg(long)]
        region_csv: Option<PathBuf>,
        /// Grid points per axis of the region map (2 … 101: one solve per point).
        #[arg(long, default_value_t = 21, allow_negative_numbers = true)]
        grid: i64,
        /// alpha axis "lo,hi" of the map (default: 0 .. 1.5 × certified upper bound).
        #[arg(long, allow_hyphen_values = true)]
        alpha_axis: Option<String>,
        /// beta axis "lo,hi" of the map (default: 0 .. 1.5 × certified upper bound).
        #[arg(long, allow_hyphen_values = true)]
        beta_axis: Option<String>,
    },
    /// Exact constant-delay margin of the fixed union topology (frequency sweep).
    ExactMargin(Common),
    /// Design gains for a modem scenario (docs §18.1): minimise the exact mean-square
    /// spectral radius ρ, or the steady error to the turning leader subject to ρ ≤ a bound.
    Design(DesignArgs),
}

#[derive(Args)]
struct DesignArgs {
    /// Modem scenario file (TOML): links, cycle, arrival process and the leader's circle.
    #[arg(long)]
    scenario: PathBuf,
    /// Follower law: pd (α, β, γ searched) or baseline (α, β). Default: the scenario's
    /// first controller.
    #[arg(long)]
    law: Option<ControlLaw>,
    /// radius (ρ of the second-moment operator) or steady-error (the worst follower's
    /// steady error of the mean to the leader's circle, with ρ ≤ --max-radius).
    #[arg(long, value_enum, default_value_t = DesignObjective::Radius)]
    objective: DesignObjective,
    /// The bound on ρ for --objective steady-error (0 < bound < 1).
    #[arg(long, default_value_t = 0.95, allow_negative_numbers = true)]
    max_radius: f64,
    /// Most objective evaluations (4 … 100000).
    #[arg(long, default_value_t = 600, allow_negative_numbers = true)]
    max_evaluations: i64,
    /// Grid points per axis of α T² ∈ [1e-4, 1] and β T ∈ [1e-3, 10] (2 … 64).
    #[arg(long, default_value_t = 9, allow_negative_numbers = true)]
    grid: i64,
    /// Print JSON instead of lines.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum DesignObjective {
    Radius,
    SteadyError,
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
    /// Follower law whose closed loop is certified: pd (eq. 27) or baseline (eq. 27
    /// without the γ term: eq. 28 with C_k = 0). Default: `certify` certifies each law of
    /// the scenario's run.controllers (pd without --scenario); the other commands take
    /// the first of them.
    #[arg(long)]
    law: Option<ControlLaw>,
    /// markov | common | fixed-union | fixed-mode:K (K 0-based). Default markov; with
    /// --scenario, `certify` certifies every phase of the run (markov while the topology
    /// switches, fixed-union after topology.switching_ends) unless this is given.
    #[arg(long)]
    variant: Option<String>,
    /// Formulation (docs §14): full (one LMI, dense; up to 12 followers), cascade (one
    /// small LMI per strongly connected block of the union graph, assembled and checked
    /// as the full one), auto (full up to 4 followers, cascade above).
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    method: MethodArg,
    // Every numeric flag takes a negative value (`--alpha -0.1`), so that it reaches the
    // one-line validation instead of clap's "unexpected argument" and usage dump.
    #[arg(long, allow_negative_numbers = true)]
    alpha: Option<f64>,
    #[arg(long, allow_negative_numbers = true)]
    beta: Option<f64>,
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// Delay upper bound h_d, s (≤ 1000).
    #[arg(long, allow_negative_numbers = true)]
    h_d: Option<f64>,
    /// Delay-rate bound r (τ̇ ≤ r < 1).
    #[arg(long, conflicts_with = "unbounded", allow_negative_numbers = true)]
    r: Option<f64>,
    /// No bound on τ̇ (sampled channel, sawtooth delay).
    #[arg(long)]
    unbounded: bool,
    /// Uniform transition rate between modes, 1/s (replaces Λ).
    #[arg(long, allow_negative_numbers = true)]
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
    /// Print every point a search evaluates (max-delay, ranges, the region map) to
    /// stderr, one "TRACE" line each: parameter, verdict, margin, solver status, time.
    #[arg(long)]
    trace: bool,
    /// The acceleration term is delivered with a constant delay (playout
    /// buffer) while positions/velocities keep τ(t) (docs §5.1).
    #[arg(long)]
    neutral_constant_delay: bool,
    /// Disable Clarabel's chordal decomposition.
    #[arg(long)]
    no_chordal: bool,
    /// Bound of the integral term (docs §4.3): jensen (smaller LMI) or rc
    /// (reciprocally convex, the larger and less conservative form).
    /// Default jensen.
    #[arg(long, value_enum)]
    form: Option<Form>,
    /// Bessel–Legendre functional of this order (0 … 8, docs §17) instead of --form: the
    /// hierarchy of Seuret & Gouaisbaut, never less than the reciprocally convex form.
    #[arg(long, allow_negative_numbers = true)]
    order: Option<i64>,
    /// With the Bessel–Legendre form: certify the one constant delay τ ≡ h_d (the setting of
    /// exact-margin) instead of every 0 ≤ τ(t) ≤ h_d with τ̇ ≤ r.
    #[arg(long)]
    constant_delay: bool,
    /// Do not reduce the SDP by the symmetries of the mode set (docs §6.1).
    #[arg(long)]
    no_symmetry: bool,
    /// Clarabel with its default equilibration and iterative refinement (off by
    /// default: on these SDPs they only cost time, docs §11).
    #[arg(long)]
    clarabel_defaults: bool,
    /// Clarabel's gap / feasibility tolerance (1e-12 … 0.01).
    #[arg(long, default_value_t = 1e-8, allow_negative_numbers = true)]
    tol: f64,
    /// Threads of the KKT factorisation of one solve (0 = Clarabel's choice; 1 is
    /// faster for these small systems, docs §11; at most 64).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    kkt_threads: i64,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Auto,
    Full,
    Cascade,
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

/// Bounds of the numeric flags (docs §9): past them a run takes unbounded time or
/// memory, or the value means nothing in double precision.
mod limits {
    /// `ranges --grid`: one certify per point, grid² points. Measured on the paper set
    /// (release, two threads): 0.07 s a point and a flat 30 MB, so 101² ≈ 10⁴ points take
    /// ≈ 12 min; the map costs ≈ 50 bytes a point (`--grid 100000`, 10¹⁰ points, ran out of memory).
    pub const MAX_GRID: i64 = 101;
    /// `max-delay --resolution`, s (the library's bound, `sweep::MIN_DELAY_RESOLUTION`).
    pub const MIN_RESOLUTION: f64 = certify::sweep::MIN_DELAY_RESOLUTION;
    /// `--h-max` and `--h-d`, s: the LMI carries h²; delays of an acoustic link are seconds.
    pub const MAX_DELAY: f64 = certify::sweep::MAX_DELAY_SEARCHED;
    /// `--rel-tol`: relative resolution of the gain intervals.
    pub const REL_TOL: (f64, f64) = (1e-4, 0.5);
    /// `--tol`: 1e-12 still ends `Solved` on the paper set; far below it double precision
    /// cannot get there (1e-300 ends `AlmostSolved`: never certified); from 1e-2 on the
    /// margin is noise.
    pub const TOL: (f64, f64) = (1e-12, 1e-2);
    /// `--kkt-threads`: each is an OS thread per solve (100 000 made one solve 100× slower).
    pub const MAX_KKT_THREADS: i64 = 64;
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

/// A number as the user would type it (`1e-300`, not 300 zeros).
fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `value` of `flag` if it lies in `[lo, hi]` (NaN never does); else the one-line error.
fn within(flag: &str, value: f64, lo: f64, hi: f64, why: &str) -> Result<f64, BadInput> {
    if value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(BadInput(format!("{flag} {} must be in [{}, {}] ({why})", show(value), show(lo), show(hi))))
    }
}

/// An axis `"lo,hi"` of the region map, `0 ≤ lo < hi` finite.
fn parse_axis(flag: &str, s: &str) -> Result<(f64, f64), BadInput> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| BadInput(format!("{flag} {s:?}: use lo,hi")))?;
    if v.len() != 2 || !(v[0] >= 0.0 && v[1] > v[0] && v[1].is_finite()) {
        return Err(BadInput(format!("{flag} {s:?}: need finite 0 ≤ lo < hi")));
    }
    Ok((v[0], v[1]))
}

/// `--grid`: points per axis of the region map.
fn grid_points(grid: i64) -> Result<usize, BadInput> {
    if (2..=limits::MAX_GRID).contains(&grid) {
        Ok(grid as usize)
    } else {
        Err(BadInput(format!(
            "--grid {grid} must be an integer in 2..={} (points per axis of the map, one solve each)",
            limits::MAX_GRID
        )))
    }
}

impl Common {
    /// The Bessel–Legendre settings asked for: `--order` (and `--constant-delay`;
    /// `--constant-delay` alone takes the default order, docs §17). Without them the forms
    /// of §4 stay the default: the measurements of §17.3 did not show the varying
    /// Bessel–Legendre form certifying more than `--form rc`, at 10–100× the time.
    fn legendre(&self) -> Result<Option<LegendreSpec>> {
        let class = if self.constant_delay { DelayClass::Constant } else { DelayClass::Varying };
        match self.order {
            Some(k) if self.form.is_some() => {
                Err(BadInput(format!("--order {k} and --form are two different functionals: give one of them")).into())
            }
            Some(k) if !(0..=legendre::MAX_ORDER as i64).contains(&k) => {
                Err(BadInput(format!("--order {k} must be an integer in 0..={}", legendre::MAX_ORDER)).into())
            }
            Some(k) => Ok(Some(LegendreSpec { order: k as usize, class })),
            None if self.constant_delay && self.form.is_some() => {
                Err(BadInput("--constant-delay needs the Bessel–Legendre form, not --form: drop --form".into()).into())
            }
            None if self.constant_delay => Ok(Some(LegendreSpec { order: legendre::DEFAULT_ORDER, class })),
            None => Ok(None),
        }
    }

    /// The problem of one law (`--law`, else the scenario's first, else pd) and the options.
    fn problem(&self) -> Result<(CertifyProblem, Options)> {
        let (p, o, s) = self.problem_and_scenario()?;
        let law = self.laws(s.as_ref())[0];
        Ok((self.law_problem(&p, law)?, o))
    }

    /// The laws to certify: `--law`, else each of the scenario's run.controllers, else pd.
    fn laws(&self, scenario: Option<&formation::scenario::Scenario>) -> Vec<ControlLaw> {
        match (self.law, scenario) {
            (Some(l), _) => vec![l],
            (None, Some(s)) => s.run.controllers.clone(),
            (None, None) => vec![ControlLaw::Pd],
        }
    }

    /// `p` (gains as eq. (27) takes them) as `law`'s closed loop (the baseline's γ = 0).
    fn law_problem(&self, p: &CertifyProblem, law: ControlLaw) -> Result<CertifyProblem> {
        if let Some(why) = certify::scenario::lmi_refusal(law) {
            return Err(BadInput(why).into());
        }
        let gains = certify::scenario::closed_loop_of(law, p.gains);
        if self.gamma.is_some_and(|g| g != 0.0) && gains.gamma == 0.0 {
            return Err(BadInput(format!(
                "--gamma is not a gain of the {law} law (it has no acceleration term): drop --gamma or give --law pd"
            ))
            .into());
        }
        Ok(CertifyProblem { gains, ..p.clone() })
    }

    /// The problem with the gains as eq. (27) takes them (before a law's closed loop), the
    /// options, and the scenario when it came from `--scenario`.
    fn problem_and_scenario(&self) -> Result<(CertifyProblem, Options, Option<formation::scenario::Scenario>)> {
        if !(self.tol >= limits::TOL.0 && self.tol < limits::TOL.1) {
            return Err(BadInput(format!(
                "--tol {} must be in [{}, {}) (Clarabel's tolerance: below it double precision cannot converge)",
                show(self.tol),
                show(limits::TOL.0),
                show(limits::TOL.1)
            ))
            .into());
        }
        if !(0..=limits::MAX_KKT_THREADS).contains(&self.kkt_threads) {
            return Err(BadInput(format!(
                "--kkt-threads {} must be in 0..={} (0 = Clarabel's choice)",
                self.kkt_threads,
                limits::MAX_KKT_THREADS
            ))
            .into());
        }
        if let Some(h) = self.h_d {
            if !(h > 0.0 && h <= limits::MAX_DELAY) {
                return Err(BadInput(format!("--h-d {} must be in (0, {}] s", show(h), limits::MAX_DELAY)).into());
            }
        }
        let mut scenario = None;
        let mut p = match (&self.problem, &self.scenario) {
            (_, Some(path)) => {
                // The PD law's closed loop is eq. (27)'s gains as given; `law_problem`
                // turns them into another law's.
                let (s, p) = certify::scenario::load(path, ControlLaw::Pd).map_err(|e| BadInput(e.to_string()))?;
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
            variant: parse_variant(self.variant.as_deref().unwrap_or("markov"))?,
            method: match self.method {
                MethodArg::Auto => Method::Auto,
                MethodArg::Full => Method::Full,
                MethodArg::Cascade => Method::Cascade,
            },
            kkt,
            verbose: self.verbose,
            trace: self.trace,
            chordal: !self.no_chordal,
            neutral_constant_delay: self.neutral_constant_delay,
            form: match self.form.unwrap_or(Form::Jensen) {
                Form::Jensen => LmiForm::Jensen,
                Form::Rc => LmiForm::ReciprocallyConvex,
            },
            tol: self.tol,
            symmetry: !self.no_symmetry,
            lean_solver: !self.clarabel_defaults,
            solver_threads: self.kkt_threads as u32, // in 0..=MAX_KKT_THREADS
            ..Options::default()
        };
        let o = match &scenario {
            Some(s) => certify::scenario::options(s, o),
            None => o,
        };
        p.validate().map_err(|e| BadInput(e.to_string()))?;
        Ok((p, o, scenario))
    }
}

/// The functional that proved (or refused) a verdict, in words.
fn form_line(spec: Option<LegendreSpec>, form: LmiForm) -> String {
    match spec {
        Some(LegendreSpec { order, class: DelayClass::Varying }) => {
            format!("bessel-legendre order {order} (0 ≤ τ(t) ≤ h_d, rate as given; docs §17)")
        }
        Some(LegendreSpec { order, class: DelayClass::Constant }) => {
            format!("bessel-legendre order {order}, constant delay τ ≡ h_d (docs §17)")
        }
        None => format!("{form:?} (docs §4.3)").to_lowercase(),
    }
}

/// A certificate's verdict as the `verdict` line prints it.
fn verdict_line(v: &certify::RunVerdict) -> String {
    match v {
        certify::RunVerdict::Certified => "CERTIFIED".to_string(),
        certify::RunVerdict::NotCertified(why) => format!("NOT CERTIFIED ({why})"),
    }
}

fn print_legendre(c: &LegendreCertificate) {
    let verdict = verdict_line(&c.verdict);
    println!("form           {}", form_line(Some(c.spec), LmiForm::Jensen));
    println!("variant        {:?}", c.variant);
    match c.spec.class {
        DelayClass::Constant => println!("delay          τ ≡ {} s (constant)", c.h_d),
        DelayClass::Varying => println!("delay          0 ≤ τ ≤ {} s, {}", c.h_d, rate_str(c.r)),
    }
    println!("verdict        {verdict}");
    println!("margin t*      {:.4e}", c.margin);
    println!(
        "solver         {} in {} iterations, {:.1} ms (call {:.1} ms); {} unknowns, Φ {}×{}",
        c.status,
        c.iterations,
        c.solve_time * 1e3,
        c.wall_time * 1e3,
        c.size.0,
        c.size.1,
        c.size.1
    );
    if let Some(k) = &c.check {
        println!(
            "check          max λ(Φ) = {:.3e} (≤ {:.1e}), min λ(P) = {:.3e}, min λ(PSD) = {:.3e}",
            k.max_eig_phi, k.lmi_threshold, k.min_eig_p, k.min_eig_psd
        );
    }
    println!("proof          none: the Bessel–Legendre form is not proof-carrying yet (docs §17)");
}

fn rate_str(r: DelayRate) -> String {
    match r {
        DelayRate::Bounded(r) => format!("τ̇ ≤ {r}"),
        DelayRate::Unbounded => "τ̇ unbounded".into(),
    }
}

fn print_certificate(law: ControlLaw, c: &Certificate) {
    let verdict = verdict_line(&c.verdict);
    println!("law            {law}");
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
    match &c.cascade {
        None => println!("method         full LMI (dense, all followers in one)"),
        Some(k) => println!(
            "method         cascade: {} blocks (largest {}), {} distinct block LMIs, depth {}, assembled check {}",
            k.blocks,
            k.largest_block,
            k.distinct,
            k.depth,
            k.scaling.map_or("not reached".to_string(), |s| format!("passed at scaling s = {s:.0e}"))
        ),
    }
    let what = if c.cascade.is_some() { "largest block: " } else { "" };
    println!(
        "size           {} unknowns, {what}LMI {}×{} ({:?} form, symmetry group of order {})",
        c.size.0, c.size.1, c.size.1, c.form, c.symmetry
    );
}

/// `certify --scenario` without `--variant`: every phase of the run (the switching one
/// and the fixed union after it) of each law, each certified on its own; certified iff
/// all are. `sampled`: a modem channel's exact sampled verdicts, added to the JSON.
fn certify_phases(
    laws: &[(ControlLaw, CertifyProblem)],
    o: &Options,
    s: &formation::scenario::Scenario,
    json: bool,
    sampled: Option<&serde_json::Value>,
    predictor: Option<&serde_json::Value>,
) -> Result<ExitCode> {
    let mut all = true;
    let mut out = Vec::new();
    let mut first = true;
    for (law, p) in laws {
        for phase in certify::scenario::phases(s) {
            let cert = certify(p, &Options { variant: phase.variant, ..*o })?;
            all &= cert.is_certified();
            if json {
                out.push(serde_json::json!({
                    "law": law, "phase": phase.name, "from": phase.from, "to": phase.to, "certificate": cert,
                }));
            } else {
                if !first {
                    println!();
                }
                first = false;
                println!("phase          {} ({} – {} s)", phase.name, phase.from, phase.to);
                print_certificate(*law, &cert);
            }
        }
    }
    if json {
        let mut doc = serde_json::json!({ "phases": out, "certified": all });
        if let Some(v) = sampled {
            doc["sampled"] = v.clone();
        }
        if let Some(v) = predictor {
            doc["predictor"] = v.clone();
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(if all { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// The sampled verdict of a modem scenario for each of its controllers (printed unless
/// `json`): whether all are mean-square stable, and the verdicts as JSON.
fn sampled_verdicts(
    s: &formation::scenario::Scenario,
    laws: &[ControlLaw],
    json: bool,
) -> Result<(bool, serde_json::Value)> {
    let mut all = true;
    let mut out = Vec::new();
    for &kind in laws {
        let Some(law) = certify::scenario::law_form(kind) else {
            // No per-cycle form of this law: the sampled verdict does not cover it.
            all = false;
            let why = format!("the sampled verdict (§18) has no per-cycle form of the {kind} law: not covered (docs/predictor-law.md §3 (b))");
            if !json {
                println!("sampled        law {kind}: {why}");
            }
            out.push(serde_json::json!({ "controller": kind.name(), "not_covered": why }));
            continue;
        };
        let problem = certify::scenario::sampled_problem(s, law).expect("a modem scenario");
        let t0 = std::time::Instant::now();
        let v = problem.verdict().map_err(|e| BadInput(format!("sampled verdict: {e}")))?;
        let secs = t0.elapsed().as_secs_f64();
        all &= v.mean_square_stable;
        if !json {
            println!(
                "sampled        law {}: spectral radius ρ = {:.6} of the second-moment operator; E|e|² × {:.6} per cycle ({} s), × {:.6} per second (rate {:.3e}/s); {} ({} block pairs, largest operator {}, worst pair of blocks at followers {} and {}; {:.3} s)",
                kind.name(),
                v.radius,
                v.radius,
                v.cycle,
                v.per_second,
                v.per_second.ln(),
                if v.mean_square_stable { "mean-square stable" } else { "NOT mean-square stable" },
                v.pairs,
                v.largest_operator,
                v.worst_pair.0,
                v.worst_pair.1,
                secs
            );
        }
        out.push(serde_json::json!({
            "controller": kind.name(), "verdict": v, "run_verdict": v.run_verdict(), "seconds": secs,
        }));
    }
    Ok((all, serde_json::Value::Array(out)))
}

/// The predictor law's exact check for each phase of the scenario (docs/predictor-law.md
/// §3; no LMI, no proof): whether every phase is certified, and the verdicts as JSON
/// (printed unless `json`; printed as the whole JSON document when `alone`).
fn predictor_verdicts(s: &formation::scenario::Scenario, json: bool, alone: bool) -> (bool, serde_json::Value) {
    let mut all = true;
    let mut out = Vec::new();
    for (phase, verdict) in certify::scenario::predictor_verdicts(s) {
        all &= verdict.is_ok();
        let line = match &verdict {
            Ok(c) => format!(
                "CERTIFIED (exact, delay-independent: acyclic union, own loops stable; worst follower {} radius {:.9}{})",
                c.follower,
                c.radius,
                if c.phase == certify::predictor::PredictorPhase::Switching { " of the second-moment operator" } else { "" }
            ),
            Err(e) => format!("NOT CERTIFIED ({e})"),
        };
        if !json {
            println!("predictor      phase {} ({} – {} s): {line}", phase.name, phase.from, phase.to);
        }
        out.push(match verdict {
            Ok(c) => serde_json::json!({ "phase": phase.name, "from": phase.from, "to": phase.to, "certificate": c }),
            Err(e) => serde_json::json!({ "phase": phase.name, "from": phase.from, "to": phase.to, "refusal": e, "why": e.to_string() }),
        });
    }
    let v = serde_json::Value::Array(out);
    if json && alone {
        let doc = serde_json::json!({ "law": "predictor", "predictor": v, "certified": all });
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    }
    (all, v)
}

/// The result of a delay search in words: only what was tested.
fn delay_line(m: &sweep::MaxDelay) -> String {
    match (m.h_d, m.first_failure) {
        (Some(h), Some(f)) => format!("max certified h_d = {h:.3} s (first failure {f:.4} s)"),
        (Some(h), None) => format!("max certified h_d = {h:.3} s (= --h-max: certified, nothing above tried)"),
        (None, Some(f)) => format!("not certified for any h_d tried, down to {f:.4} s (≤ the resolution)"),
        (None, None) => "no h_d tried".into(),
    }
}

/// The exact margin in words; no margin when there is none (unstable without delay, or a
/// neutral difference operator that is unstable for arbitrarily small delays).
fn margin_line(union: &certify::TopologyMode, p: &CertifyProblem, m: &certify::margin::DelayMargin) -> String {
    // The reasons delay_margin returns τ* = 0, in the order it cannot tell apart.
    let radius = certify::spectral_radius(&(&union.l1 * p.gains.gamma));
    if radius >= 1.0 {
        format!(
            "no delay margin: the difference operator is unstable, ρ(γL1) = {radius:.4} ≥ 1 \
             (unstable for arbitrarily small delays; reduce γ)"
        )
    } else if !m.stable_at_zero {
        "unstable at τ = 0 ((I − C)⁻¹(A + B) is not Hurwitz): no delay margin".into()
    } else if m.tau.is_infinite() {
        "no crossing of the imaginary axis: stable for every constant delay".into()
    } else {
        format!("exact delay margin τ* = {:.4} s at ω = {:.4} rad/s", m.tau, m.omega)
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let threads = sweep::default_threads();
    match cli.cmd {
        Cmd::Certify(c) => {
            let (p, o, scenario) = c.problem_and_scenario()?;
            if let (Some(line), false) = (scenario.as_ref().and_then(certify::scenario::channel_derivation), c.json) {
                println!("channel        {line}");
            }
            // A modem channel: the exact mean-square verdict of the sampled loop (§18).
            let sampled = match &scenario {
                Some(s) if s.modem().is_some() => Some(sampled_verdicts(s, &c.laws(Some(s)), c.json)?),
                _ => None,
            };
            if let Some(gap) = scenario.as_ref().and_then(certify::scenario::channel_refusal) {
                // The channel is beyond the LMI certificate: no LMI is solved, the
                // verdict is the sampled one.
                let (stable, verdicts) = sampled.expect("a channel refusal is a modem channel's");
                if c.json {
                    let why = certify::Refusal::from(certify::Reason::ChannelNotCovered { channel: gap });
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&serde_json::json!({
                            "phases": [], "certified": stable, "lmi_refusal": why, "sampled": verdicts,
                        }))?
                    );
                } else {
                    println!("lmi            not applicable: {gap}");
                    println!(
                        "verdict        {}",
                        if stable {
                            "MEAN-SQUARE STABLE (exact test of the sampled channel, §18)"
                        } else if c.laws(scenario.as_ref()).iter().any(|l| certify::scenario::law_form(*l).is_none()) {
                            "NOT CERTIFIED (the sampled verdict, §18, does not cover every law asked)"
                        } else {
                            "NOT MEAN-SQUARE STABLE (exact test of the sampled channel, §18)"
                        }
                    );
                }
                return Ok(if stable { ExitCode::SUCCESS } else { ExitCode::from(1) });
            }
            // A law outside the LMI (the predictor) gets its own exact check with a
            // scenario, and is refused in one line without one.
            let (lmi_laws, own_check): (Vec<_>, Vec<_>) =
                c.laws(scenario.as_ref()).into_iter().partition(|l| l.has_eq28_loop());
            let predictor = match (&scenario, own_check.is_empty()) {
                (_, true) => None,
                (Some(s), false) if c.variant.is_none() && c.legendre()?.is_none() => {
                    Some(predictor_verdicts(s, c.json, lmi_laws.is_empty() && sampled.is_none()))
                }
                _ => return Err(BadInput(certify::scenario::lmi_refusal(own_check[0]).unwrap_or_default()).into()),
            };
            if lmi_laws.is_empty() {
                let Some((ok, v)) = predictor else {
                    return Err(
                        BadInput("no follower law to certify: give --law or list run.controllers".into()).into()
                    );
                };
                if c.json && sampled.is_some() {
                    let doc = serde_json::json!({ "predictor": v, "sampled": sampled.as_ref().map(|x| &x.1), "certified": ok });
                    println!("{}", serde_json::to_string_pretty(&doc)?);
                }
                return Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) });
            }
            let laws =
                lmi_laws.into_iter().map(|law| Ok((law, c.law_problem(&p, law)?))).collect::<Result<Vec<_>>>()?;
            if let Some(spec) = c.legendre()? {
                // The Bessel–Legendre form of each law's own closed loop.
                let mut all = true;
                for (i, (law, p)) in laws.iter().enumerate() {
                    let cert = legendre::certify(p, &o, spec)?;
                    all &= cert.is_certified();
                    if c.json {
                        let mut v = serde_json::to_value(&cert)?;
                        v["law"] = serde_json::json!(law);
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        if i > 0 {
                            println!();
                        }
                        println!("law: {law}");
                        print_legendre(&cert);
                    }
                }
                return Ok(if all { ExitCode::SUCCESS } else { ExitCode::from(1) });
            }
            if let (Some(s), None) = (&scenario, &c.variant) {
                let code = certify_phases(
                    &laws,
                    &o,
                    s,
                    c.json,
                    sampled.as_ref().map(|x| &x.1),
                    predictor.as_ref().map(|x| &x.1),
                )?;
                // All must hold: the LMI certificate, the sampled verdict, the predictor's.
                return Ok(match (sampled, predictor) {
                    (Some((false, _)), _) | (_, Some((false, _))) => ExitCode::from(1),
                    _ => code,
                });
            }
            let mut all = true;
            let mut out = Vec::new();
            for (i, (law, p)) in laws.iter().enumerate() {
                let cert = certify(p, &o)?;
                all &= cert.is_certified();
                if c.json {
                    let mut v = serde_json::to_value(&cert)?;
                    v["law"] = serde_json::json!(law);
                    out.push(v);
                } else {
                    if i > 0 {
                        println!();
                    }
                    print_certificate(*law, &cert);
                }
            }
            if c.json {
                // One law: its certificate; several: each, and whether all are certified.
                let v = match <[_; 1]>::try_from(out) {
                    Ok([one]) => one,
                    Err(out) => serde_json::json!({ "certificates": out, "certified": all }),
                };
                println!("{}", serde_json::to_string_pretty(&v)?);
            }
            Ok(if all { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::MaxDelay { c, resolution, h_max } => {
            within("--h-max", h_max, limits::MIN_RESOLUTION, limits::MAX_DELAY, "s")?;
            within("--resolution", resolution, limits::MIN_RESOLUTION, h_max, "s, at most --h-max")?;
            let (p, o) = c.problem()?;
            let t0 = std::time::Instant::now();
            let spec = c.legendre()?;
            let m = match spec {
                Some(spec) => legendre::max_delay(&p, &o, spec, resolution, h_max)?,
                None => sweep::max_delay(&p, &o, resolution, h_max, threads)?,
            };
            let secs = t0.elapsed().as_secs_f64();
            let form = form_line(spec, o.form);
            if c.json {
                println!(
                    "{}",
                    serde_json::json!({"max_delay": m, "variant": o.variant, "gains": p.gains, "r": p.r, "seconds": secs,
                        "form": form, "legendre": spec})
                );
            } else {
                println!("form {form}");
                println!(
                    "variant {:?}, {}, α = {}, β = {}, γ = {}",
                    o.variant,
                    rate_str(p.r),
                    p.gains.alpha,
                    p.gains.beta,
                    p.gains.gamma
                );
                println!("{}, {} solves, {secs:.2} s", delay_line(&m), m.solves);
            }
            Ok(if m.h_d.is_some() { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::Ranges { c, rel_tol, max_delay, region_csv, grid, alpha_axis, beta_axis } => {
            if c.order.is_some() || c.constant_delay {
                return Err(BadInput("--order and --constant-delay are for certify and max-delay only".into()).into());
            }
            within("--rel-tol", rel_tol, limits::REL_TOL.0, limits::REL_TOL.1, "relative resolution")?;
            let grid = grid_points(grid)?;
            // Explicit axes are checked before any solve; the defaults need the ranges.
            let alpha_axis = alpha_axis.as_deref().map(|s| parse_axis("--alpha-axis", s)).transpose()?;
            let beta_axis = beta_axis.as_deref().map(|s| parse_axis("--beta-axis", s)).transpose()?;
            let (p, o) = c.problem()?;
            let t0 = std::time::Instant::now();
            let spec = sweep::AnalyzeSpec { delay: max_delay.then_some((0.01, 20.0)), rel_tol, cap: 64.0 };
            let sweep::Analysis { max_delay, ranges: rs } = sweep::analyze(&p, &o, &spec, threads)?;
            let t_ranges = t0.elapsed().as_secs_f64();
            let mut region = None;
            if let Some(path) = &region_csv {
                let axis = |given: Option<(f64, f64)>, r: &GainRange| {
                    given.unwrap_or((0.0, 1.5 * r.upper.unwrap_or(2.0 * r.nominal)))
                };
                let (a0, a1) = axis(alpha_axis, &rs[0]);
                let (b0, b1) = axis(beta_axis, &rs[1]);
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
                if let Some(m) = &max_delay {
                    println!("{}", delay_line(m));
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
            if c.order.is_some() || c.constant_delay {
                return Err(BadInput("--order and --constant-delay are for certify and max-delay only".into()).into());
            }
            let (p, _) = c.problem()?;
            let u = union_mode(&p.modes);
            let m = delay_margin(&u, p.gains, 4000);
            if c.json {
                println!("{}", serde_json::to_string(&m)?);
            } else {
                println!("fixed union topology, constant delay: {}", margin_line(&u, &p, &m));
            }
            Ok(if m.stable_at_zero && m.tau > p.h_d { ExitCode::SUCCESS } else { ExitCode::from(1) })
        }
        Cmd::Design(d) => design_gains(&d),
    }
}

/// `lmi-tool design`: the library's search (`certify::design`), printed.
fn design_gains(d: &DesignArgs) -> Result<ExitCode> {
    use certify::design::{design, DesignError, DesignOptions, Helix, Objective};
    let s = formation::files::load_scenario(&d.scenario).map_err(|e| BadInput(e.to_string()))?;
    let law = d.law.unwrap_or(s.run.controllers[0]);
    let Some(form) = certify::scenario::law_form(law) else {
        return Err(BadInput(format!(
            "the {law} law has no sampled closed loop of eq. (27)'s form to design for (docs §18.1); use --law pd or --law baseline"
        ))
        .into());
    };
    let Some(base) = certify::scenario::sampled_problem(&s, form) else {
        return Err(BadInput(format!(
            "{}: not a modem channel; `design` designs for the sampled modem loop (docs §18.1)",
            d.scenario.display()
        ))
        .into());
    };
    let helix = Helix { radius: s.leader.path.radius, angular_rate: s.leader.path.angular_rate };
    let objective = match d.objective {
        DesignObjective::Radius => Objective::Radius,
        DesignObjective::SteadyError => Objective::SteadyError { helix, max_radius: d.max_radius },
    };
    let o = DesignOptions {
        grid: usize::try_from(d.grid).unwrap_or(0),
        max_evaluations: usize::try_from(d.max_evaluations).unwrap_or(0),
        ..DesignOptions::new(objective)
    };
    // The scenario's own gains, for comparison.
    let shipped = base.verdict().map_err(|e| BadInput(format!("sampled verdict: {e}")))?;
    let shipped_error = certify::design::steady_error(&base, helix, certify::design::SAMPLES).ok();
    let designed = match design(&base, &o) {
        Ok(x) => x,
        Err(e @ (DesignError::NotStable { .. } | DesignError::Infeasible { .. })) => {
            if d.json {
                println!("{}", serde_json::json!({ "designed": null, "why": e.to_string() }));
            } else {
                println!("no design      {e}");
            }
            return Ok(ExitCode::from(1));
        }
        Err(e) => return Err(BadInput(format!("design: {e}")).into()),
    };
    let designed_error = certify::design::steady_error(
        &certify::sampled::SampledProblem {
            alpha: designed.alpha,
            beta: designed.beta,
            gamma: designed.gamma,
            ..base.clone()
        },
        helix,
        certify::design::SAMPLES,
    )
    .ok();
    if d.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "law": law.name(), "objective": o.objective, "designed": designed,
                "designed_steady_error": designed_error,
                "shipped": { "alpha": base.alpha, "beta": base.beta, "gamma": base.gamma,
                             "verdict": shipped, "steady_error": shipped_error },
            }))?
        );
    } else {
        let err = |e: &Option<certify::design::SteadyError>| match e {
            Some(e) => format!(
                "steady error of the mean {:.3} m (worst follower; per follower {}){}",
                e.worst,
                e.rms.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", "),
                if e.deterministic { "" } else { ", a lower bound on the RMS error" }
            ),
            None => "steady error: none (the mean system is not stable)".into(),
        };
        println!(
            "shipped        law {}: α = {:.4e}, β = {:.4e}, γ = {:.4}: ρ = {:.6}; {}",
            law.name(),
            base.alpha,
            base.beta,
            base.gamma,
            shipped.radius,
            err(&shipped_error)
        );
        let v = &designed.verdict;
        println!(
            "designed       law {}: α = {:.4e}, β = {:.4e}, γ = {:.4}: ρ = {:.6} per cycle ({} s), × {:.6} per second; {}",
            law.name(),
            designed.alpha,
            designed.beta,
            designed.gamma,
            v.radius,
            v.cycle,
            v.per_second,
            if v.mean_square_stable { "mean-square stable" } else { "NOT mean-square stable" }
        );
        println!("               {}", err(&designed_error));
        println!(
            "search         objective {} = {:.6}; {} evaluations, {:.2} s",
            match d.objective {
                DesignObjective::Radius => "ρ".to_string(),
                DesignObjective::SteadyError => format!("steady error (m) with ρ ≤ {}", d.max_radius),
            },
            designed.objective_value,
            designed.evaluations,
            designed.seconds
        );
    }
    Ok(ExitCode::SUCCESS)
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
