//! `[channel.modem]` (docs/model.md, "The modem channel": every key with its unit) →
//! a validated [`ModemSpec`]: the physical layer, the losses, the MAC, and a cycle on
//! the control grid.

use super::checks::{invalid, non_negative, positive};
use super::ScenarioError;
use crate::modem::{GilbertElliott, Mac, ModemSpec, SnrModel};
use serde::{Deserialize, Serialize};

/// Most bytes a modem frame may have (a frame's duration is bounded by it).
const MAX_FRAME_BYTES: i64 = 65_536;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModem {
    #[serde(default = "default_sound_speed")]
    sound_speed: f64,
    max_range: f64,
    bit_rate: f64,
    /// Signed so that a negative count reaches the one-line check.
    frame_bytes: i64,
    #[serde(default)]
    preamble: f64,
    #[serde(default)]
    separation_margin: f64,
    mac: Mac,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    loss: Option<RawLoss>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    snr: Option<SnrModel>,
}

/// `[channel.modem.loss]`: a Gilbert–Elliott chain, with the bad state's exit given as
/// `bad_to_good` (q, per frame) or as `mean_burst` (frames spent in the bad state on
/// average, 1/q): exactly one of the two.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoss {
    good_to_bad: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bad_to_good: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mean_burst: Option<f64>,
    #[serde(default)]
    loss_good: f64,
    #[serde(default = "one")]
    loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

fn default_sound_speed() -> f64 {
    1500.0
}

impl RawModem {
    /// The modems of vehicles 0..=n on a control grid of `period` s.
    pub(super) fn check(&self, file: &str, n: usize, period: f64) -> Result<ModemSpec, ScenarioError> {
        self.check_physical(file)?;
        let loss = self.loss.as_ref().map(|l| l.check(file)).transpose()?;
        if let Some(snr) = &self.snr {
            check_snr(file, snr)?;
        }
        let mut spec = ModemSpec {
            sound_speed: self.sound_speed,
            max_range: self.max_range,
            bit_rate: self.bit_rate,
            frame_bytes: self.frame_bytes as u32,
            preamble: self.preamble,
            mac: self.mac.clone(),
            order: Vec::new(),
            loss,
            snr: self.snr,
            separation_margin: self.separation_margin,
        };
        spec.order = check_mac(file, &spec, n)?;
        check_cycle_on_grid(file, &spec, period)?;
        Ok(spec)
    }

    fn check_physical(&self, file: &str) -> Result<(), ScenarioError> {
        positive(file, "channel.modem.sound_speed", self.sound_speed)?;
        positive(file, "channel.modem.max_range", self.max_range)?;
        positive(file, "channel.modem.bit_rate", self.bit_rate)?;
        non_negative(file, "channel.modem.preamble", self.preamble)?;
        non_negative(file, "channel.modem.separation_margin", self.separation_margin)?;
        if !(1..=MAX_FRAME_BYTES).contains(&self.frame_bytes) {
            return Err(invalid(
                file,
                "channel.modem.frame_bytes",
                format!("is {}; give the bytes of one frame, 1 to {MAX_FRAME_BYTES}", self.frame_bytes),
            ));
        }
        Ok(())
    }
}

fn probability(file: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(file, key, format!("is {v}; a probability must lie in [0, 1]")))
    }
}

impl RawLoss {
    /// The chain, with q from `bad_to_good` or 1 / `mean_burst`, every probability in
    /// [0, 1], and a chain that moves.
    fn check(&self, file: &str) -> Result<GilbertElliott, ScenarioError> {
        let bad_to_good = match (self.bad_to_good, self.mean_burst) {
            (Some(q), None) => q,
            (None, Some(b)) if b.is_finite() && b >= 1.0 => 1.0 / b,
            (None, Some(b)) => {
                return Err(invalid(
                    file,
                    "channel.modem.loss.mean_burst",
                    format!("is {b}; give the bad state's mean length in frames, ≥ 1"),
                ))
            }
            _ => {
                return Err(invalid(
                    file,
                    "channel.modem.loss",
                    "needs exactly one of bad_to_good (per frame) or mean_burst (frames, = 1/bad_to_good)".into(),
                ))
            }
        };
        let g = GilbertElliott {
            good_to_bad: self.good_to_bad,
            bad_to_good,
            loss_good: self.loss_good,
            loss_bad: self.loss_bad,
        };
        probability(file, "channel.modem.loss.good_to_bad", g.good_to_bad)?;
        probability(file, "channel.modem.loss.bad_to_good", g.bad_to_good)?;
        probability(file, "channel.modem.loss.loss_good", g.loss_good)?;
        probability(file, "channel.modem.loss.loss_bad", g.loss_bad)?;
        if g.good_to_bad + g.bad_to_good == 0.0 {
            return Err(invalid(
                file,
                "channel.modem.loss",
                "has good_to_bad = bad_to_good = 0: the chain never moves and has no long-run loss rate; give one of them > 0".into(),
            ));
        }
        Ok(g)
    }
}

fn check_snr(file: &str, snr: &SnrModel) -> Result<(), ScenarioError> {
    for (key, v) in [
        ("channel.modem.snr.source_level_db", snr.source_level_db),
        ("channel.modem.snr.noise_level_db", snr.noise_level_db),
    ] {
        if !v.is_finite() {
            return Err(invalid(file, key, format!("is {v}; give a finite level in dB re 1 µPa")));
        }
    }
    positive(file, "channel.modem.snr.frequency_khz", snr.frequency_khz)?;
    positive(file, "channel.modem.snr.bandwidth_hz", snr.bandwidth_hz)?;
    non_negative(file, "channel.modem.snr.spreading", snr.spreading)?;
    Ok(())
}

/// The MAC fits the frame; the senders' order (TDMA: as given, or 0..=n; ALOHA: 0..=n).
fn check_mac(file: &str, spec: &ModemSpec, n: usize) -> Result<Vec<usize>, ScenarioError> {
    let frame = spec.frame_duration();
    match &spec.mac {
        Mac::Tdma { slot, guard, order } => {
            positive(file, "channel.modem.mac.slot", *slot)?;
            non_negative(file, "channel.modem.mac.guard", *guard)?;
            if frame + guard > *slot {
                return Err(invalid(
                    file,
                    "channel.modem.mac.slot",
                    format!(
                        "is {slot} s, but a frame takes {frame} s (preamble + 8·frame_bytes / bit_rate) and the guard {guard} s; lengthen the slot, shorten the frame or raise the bit rate"
                    ),
                ));
            }
            let order = order.clone().unwrap_or_else(|| (0..=n).collect());
            check_tdma_order(file, &order, n)?;
            Ok(order)
        }
        Mac::Aloha { cycle } => {
            positive(file, "channel.modem.mac.cycle", *cycle)?;
            // The window depends on the cycle only through `spec.mac`, already set.
            if spec.aloha_window() <= 0.0 {
                return Err(invalid(
                    file,
                    "channel.modem.mac.cycle",
                    format!(
                        "is {cycle} s, but a frame takes {frame} s and crosses max_range in {} s: no send time lets it arrive within its cycle; lengthen the cycle",
                        spec.max_range / spec.sound_speed
                    ),
                ));
            }
            Ok((0..=n).collect())
        }
    }
}

/// A TDMA order names vehicles of the formation, each once, and is not empty.
fn check_tdma_order(file: &str, order: &[usize], n: usize) -> Result<(), ScenarioError> {
    let bad = |problem: String| invalid(file, "channel.modem.mac.order", problem);
    if order.is_empty() {
        return Err(bad("is empty; list the vehicles that send, in slot order".into()));
    }
    let mut seen = vec![false; n + 1];
    for &v in order {
        if v > n {
            return Err(bad(format!("names vehicle {v}, but the formation has vehicles 0..={n}")));
        }
        if std::mem::replace(&mut seen[v], true) {
            return Err(bad(format!("lists vehicle {v} twice; give each sender one slot")));
        }
    }
    Ok(())
}

/// The epochs fall on the control grid: the cycle is a whole number (≥ 1) of periods.
fn check_cycle_on_grid(file: &str, spec: &ModemSpec, period: f64) -> Result<(), ScenarioError> {
    let cycle = spec.cycle();
    let steps = cycle / period;
    if (steps - steps.round()).abs() > 1e-9 * steps || steps.round() < 1.0 {
        return Err(invalid(
            file,
            "channel.modem.mac",
            format!(
                "gives a cycle of {cycle} s, not a whole number of control periods ({period} s): the epochs must fall on the control grid; change the slot (or cycle) or run.control_period"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A TDMA modem like the shipped one: 5 slots of 4 s over vehicles 0..=4, a frame of
    /// 0.2 + 8·192/520 = 3.154 s and a guard of 0.75 s inside each slot.
    const TDMA: &str = "max_range = 2000.0\nbit_rate = 520.0\nframe_bytes = 192\npreamble = 0.2\n\
                        mac = { kind = \"tdma\", slot = 4.0, guard = 0.75, order = [0, 1, 2, 3, 4] }\n";

    fn check(text: &str) -> Result<ModemSpec, ScenarioError> {
        toml::from_str::<RawModem>(text).unwrap().check("s.toml", 4, 0.05)
    }

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    #[test]
    fn a_tdma_modem_gives_its_cycle_and_order() {
        let m = check(TDMA).unwrap();
        // 5 slots × 4 s; frame 0.2 + 8·192/520 s, by hand.
        assert_eq!((m.cycle(), m.order.clone()), (20.0, vec![0, 1, 2, 3, 4]));
        assert!((m.frame_duration() - (0.2 + 1536.0 / 520.0)).abs() < 1e-12);
        let default_order = check(&TDMA.replace(", order = [0, 1, 2, 3, 4]", "")).unwrap();
        assert_eq!(default_order.order, [0, 1, 2, 3, 4]);
    }

    #[test]
    fn each_bad_value_names_its_key() {
        for (from, to, key) in [
            ("max_range = 2000.0", "max_range = 0.0", "channel.modem.max_range"),
            ("frame_bytes = 192", "frame_bytes = -1", "channel.modem.frame_bytes"),
            ("frame_bytes = 192", "frame_bytes = 65537", "channel.modem.frame_bytes"),
            ("preamble = 0.2", "preamble = -0.1", "channel.modem.preamble"),
            ("preamble = 0.2", "preamble = 0.4", "channel.modem.mac.slot"),
            ("slot = 4.0", "slot = 3.0", "channel.modem.mac.slot"),
            ("[0, 1, 2, 3, 4]", "[0, 1, 2, 3, 5]", "channel.modem.mac.order"),
            ("[0, 1, 2, 3, 4]", "[0, 1, 1]", "channel.modem.mac.order"),
            ("[0, 1, 2, 3, 4]", "[]", "channel.modem.mac.order"),
            // 4 slots of 4.01 s: a cycle of 16.04 s is 320.8 periods of 0.05 s.
            (
                "slot = 4.0, guard = 0.75, order = [0, 1, 2, 3, 4]",
                "slot = 4.01, guard = 0.75, order = [0, 1, 2, 3]",
                "channel.modem.mac",
            ),
        ] {
            assert_eq!(key_of(check(&TDMA.replace(from, to)).unwrap_err()), key, "{to}");
        }
    }

    #[test]
    fn aloha_needs_a_window_to_send_in() {
        let aloha = |cycle: f64| {
            TDMA.replace(
                "kind = \"tdma\", slot = 4.0, guard = 0.75, order = [0, 1, 2, 3, 4]",
                &format!("kind = \"aloha\", cycle = {cycle:?}"),
            )
        };
        // F + max_range / c = 3.154 + 1.333 s: a 4 s cycle leaves no window, 5 s does.
        assert_eq!(key_of(check(&aloha(4.0)).unwrap_err()), "channel.modem.mac.cycle");
        assert_eq!(check(&aloha(5.0)).unwrap().order, [0, 1, 2, 3, 4]);
    }

    #[test]
    fn losses_take_exactly_one_exit_and_must_move() {
        let with = |loss: &str| format!("{TDMA}[loss]\n{loss}\n");
        let g = check(&with("good_to_bad = 0.1\nmean_burst = 4.0")).unwrap().loss.unwrap();
        assert_eq!((g.bad_to_good, g.loss_good, g.loss_bad), (0.25, 0.0, 1.0), "1 / 4 frames, defaults");
        assert_eq!(key_of(check(&with("good_to_bad = 0.1")).unwrap_err()), "channel.modem.loss");
        assert_eq!(
            key_of(check(&with("good_to_bad = 0.1\nbad_to_good = 0.5\nmean_burst = 2.0")).unwrap_err()),
            "channel.modem.loss"
        );
        assert_eq!(
            key_of(check(&with("good_to_bad = 0.1\nmean_burst = 0.5")).unwrap_err()),
            "channel.modem.loss.mean_burst"
        );
        assert_eq!(
            key_of(check(&with("good_to_bad = 1.5\nbad_to_good = 0.5")).unwrap_err()),
            "channel.modem.loss.good_to_bad"
        );
        assert_eq!(key_of(check(&with("good_to_bad = 0.0\nbad_to_good = 0.0")).unwrap_err()), "channel.modem.loss");
    }
}
