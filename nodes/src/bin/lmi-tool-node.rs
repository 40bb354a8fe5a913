//! `lmi-tool-node`: certifies the scenario's gains once at start-up (crates/certify), for
//! each follower law of the scenario's `run.controllers` (or the `--law` given), and
//! publishes one message per law on /formation/certified_gains, latched (reliable,
//! transient-local, depth = the number of laws), so vehicles that start later still get
//! every one; each message names its law and a follower uses its own law's only
//! (docs/distributed.md). It then keeps serving until stopped (or for `--exit-after`
//! seconds).

use anyhow::Result;
use certify::Variant;
use clap::{Parser, ValueEnum};
use formation::control::ControlLaw;
use formation_nodes::msg::{self, CertifiedGains};
use formation_nodes::ros::{self, log, RosNode};
use formation_nodes::{exit, names};
use ros2_client::qos::History;
use ros2_client::ParameterValue;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum VariantArg {
    /// Mode-dependent Lyapunov matrices with the Markov generator (the paper's setting).
    Markov,
    /// One common Lyapunov matrix: any switching.
    Common,
    /// The union graph held fixed (followers refuse its proof: it does not cover the
    /// scenario's switching; for studies only).
    FixedUnion,
}

/// Certifies a scenario's gains and publishes them for the formation.
#[derive(Parser, Debug)]
#[command(name = "lmi-tool-node", version)]
struct Args {
    /// Scenario file (TOML), the same every node of the formation reads.
    #[arg(long)]
    scenario: PathBuf,
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, allow_negative_numbers = true)]
    domain: Option<u16>,
    /// Lyapunov–Krasovskii condition to test.
    #[arg(long, value_enum, default_value = "markov")]
    variant: VariantArg,
    /// Certify only this follower law (default: every law of the scenario's run.controllers).
    #[arg(long)]
    law: Option<ControlLaw>,
    /// Exit after this many seconds, 0 to 10⁹ (default: serve until stopped).
    #[arg(long, allow_negative_numbers = true)]
    exit_after: Option<f64>,
    #[command(flatten)]
    security: formation_nodes::ros::SecurityArgs,
    #[command(flatten)]
    launcher: formation_nodes::supervision::LauncherArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Err(e) = args.launcher.arm({
        let me = format!("/{}", names::LMI_NODE);
        move |m: &str| log(&me, m)
    }) {
        log(&format!("/{}", names::LMI_NODE), &format!("error: {e}"));
        return ExitCode::from(exit::BAD_INPUT);
    }
    match run(args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            log(&format!("/{}", names::LMI_NODE), &format!("error: {e:#}"));
            ExitCode::from(exit::of_error(&e))
        }
    }
}

/// Longest `--exit-after` (about 31 years): beyond it the deadline could overflow the clock.
const MAX_EXIT_AFTER: f64 = 1e9;

fn run(args: Args) -> Result<u8> {
    let me = format!("/{}", names::LMI_NODE);
    let (scenario, domain, exit_after) = match check_arguments(&args, &me) {
        Ok(x) => x,
        Err(code) => return Ok(code),
    };
    let variant = match args.variant {
        VariantArg::Markov => Variant::Markov,
        VariantArg::Common => Variant::Common,
        VariantArg::FixedUnion => Variant::FixedUnion,
    };
    // Start the node first: discovery runs while the solver works.
    let mut node = RosNode::new_secured(
        args.security.keystore(),
        domain,
        "/",
        names::LMI_NODE,
        &[
            ("scenario", ParameterValue::String(args.scenario.display().to_string())),
            ("variant", ParameterValue::String(format!("{variant:?}"))),
            (
                "gains",
                ParameterValue::DoubleArray(vec![scenario.gains.alpha, scenario.gains.beta, scenario.gains.gamma]),
            ),
            ("certified", ParameterValue::Boolean(false)),
            ("margin", ParameterValue::Double(f64::NAN)),
        ],
    )?;
    let laws = args.law.map_or_else(|| scenario.run.controllers.clone(), |l| vec![l]);
    // One latched sample per law, all kept for late joiners.
    let qos = ros::latched_qos().history(History::KeepLast { depth: laws.len() });
    let publisher = node.publisher::<CertifiedGains>(names::CERTIFIED_GAINS, qos)?;
    let mut all_certified = true;
    let mut margins = Vec::new();
    for law in laws.iter().copied() {
        let (certified, margin) = certify_and_publish(&me, domain, &scenario, law, variant, &publisher);
        all_certified &= certified;
        margins.push(margin);
    }
    // The parameters: certified iff every published law is; the smallest margin (NaN if a
    // solver did not run).
    node.set_parameter("certified", ParameterValue::Boolean(all_certified));
    let smallest =
        margins.iter().copied().fold(f64::INFINITY, |a, b| if a.is_nan() || b.is_nan() { f64::NAN } else { a.min(b) });
    node.set_parameter("margin", ParameterValue::Double(smallest));

    let until = exit_after.map(|d| Instant::now() + d);
    loop {
        std::thread::sleep(Duration::from_millis(200));
        if until.is_some_and(|u| Instant::now() >= u) {
            return Ok(0);
        }
    }
}

/// `--exit-after`, the scenario and the domain, checked before any DDS participant
/// exists; Err(exit code) after one line naming the flag.
fn check_arguments(
    args: &Args,
    me: &str,
) -> std::result::Result<(formation::scenario::Scenario, u16, Option<Duration>), u8> {
    let exit_after = match args.exit_after {
        Some(s) if !(0.0..=MAX_EXIT_AFTER).contains(&s) => {
            log(me, &format!("error: --exit-after {s}: give a number of seconds from 0 to {MAX_EXIT_AFTER:e}"));
            return Err(exit::BAD_INPUT);
        }
        other => other.map(Duration::from_secs_f64),
    };
    let scenario = match formation_nodes::load_scenario(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            log(me, &format!("{e}"));
            return Err(exit::BAD_INPUT);
        }
    };
    match ros::domain_id(args.domain) {
        Ok(d) => Ok((scenario, d, exit_after)),
        Err(e) => {
            log(me, &format!("error: {e}"));
            Err(exit::BAD_INPUT)
        }
    }
}

/// Certifies `law`'s closed loop for the scenario and publishes the message (with its
/// proof). Returns (certified, margin).
fn certify_and_publish(
    me: &str,
    domain: u16,
    scenario: &formation::scenario::Scenario,
    law: ControlLaw,
    variant: Variant,
    publisher: &ros2_client::Publisher<CertifiedGains>,
) -> (bool, f64) {
    let problem = certify::scenario::problem(scenario, law);
    log(
        me,
        &format!(
            "domain {domain}: certifying the {law} law's closed loop, α={} β={} γ={} over {} modes of {:?}, h_d = {} s, r = {:?}",
            problem.gains.alpha,
            problem.gains.beta,
            problem.gains.gamma,
            problem.modes.len(),
            scenario.name,
            problem.h_d,
            problem.r
        ),
    );
    let t0 = Instant::now();
    // The proof (the solved decision matrices) travels with the gains so that every
    // follower re-checks it for its own scenario (formation_nodes::gains).
    let (m, proof) = formation_nodes::gains::certificate_message(scenario, law, variant, msg::Time::now());
    let (certified, margin, reason) = (m.certified, m.margin, m.reason.clone());
    let verdict = match &proof {
        Some(p) if certified => format!("CERTIFIED, with a proof of {} scalars", p.witness.len()),
        _ if certified => "CERTIFIED".to_string(),
        _ => format!("NOT certified: {reason}"),
    };
    log(
        me,
        &format!(
            "{law} law: {verdict} (margin {margin:.3e}, {:.2} s); publishing on {} (latched)",
            t0.elapsed().as_secs_f64(),
            names::CERTIFIED_GAINS
        ),
    );
    println!("lmi-tool-node: {law} law: {verdict}; margin {margin:.3e}; α={} β={} γ={}", m.alpha, m.beta, m.gamma);
    ros::publish(publisher, m);
    (certified, margin)
}
