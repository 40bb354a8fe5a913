//! `[channel]`: the paper's channel (τ(t), optional acceleration playout) or the modem
//! channel (`model = "modem"`, `[channel.modem]`), and the memory their delays take.

use super::checks::{invalid, non_negative};
use super::modem::RawModem;
use super::{limits, Scenario, ScenarioError};
use crate::channel::{AcousticChannel, ChannelTiming, DelayModel};
use crate::modem::{ModemChannel, ModemSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawChannel {
    /// `paper` (τ(t) and the Markov chain of `[topology]`) or `modem` (`[channel.modem]`).
    #[serde(default)]
    model: ModelKey,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    delay: Option<DelayModel>,
    /// Acceleration playout K in control steps (docs/certification.md §5.1); absent:
    /// eq. (27) as printed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    acceleration_playout_steps: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    modem: Option<RawModem>,
}

/// `channel.model` as written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ModelKey {
    #[default]
    Paper,
    Modem,
}

/// Which channel a scenario runs.
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelModel {
    /// The paper's: the delay τ(t) of `channel.delay`, the links of the Markov mode in
    /// force (`topology.rate(s)`, `topology.switching_ends`).
    Paper,
    /// Modems (`crate::modem`): the delay is the epoch sawtooth and the links up come
    /// from the MAC and the losses, over the union graph.
    Modem(ModemSpec),
}

impl ChannelModel {
    pub fn modem(&self) -> Option<&ModemSpec> {
        match self {
            ChannelModel::Paper => None,
            ChannelModel::Modem(m) => Some(m),
        }
    }
}

impl RawChannel {
    /// The channel of vehicles 0..=n on a control grid of `period` s: its timing and
    /// its model.
    pub(super) fn check(
        &self,
        file: &str,
        n: usize,
        period: f64,
    ) -> Result<(ChannelTiming, ChannelModel), ScenarioError> {
        let (delay, model) = match self.model {
            ModelKey::Paper => (self.paper_delay(file)?, ChannelModel::Paper),
            ModelKey::Modem => {
                let spec = self.modem_spec(file, n, period)?;
                (DelayModel::Epoch { cycle: spec.cycle() }, ChannelModel::Modem(spec))
            }
        };
        let delay_key = check_delay(file, &delay)?;
        let playout = self.acceleration_playout_steps;
        check_history(file, &delay, delay_key, playout, n, period)?;
        let timing = ChannelTiming { period, delay, acceleration_playout: playout };
        if let Some(k) = playout {
            let lag = timing.max_lag_steps();
            if k < lag {
                return Err(invalid(
                    file,
                    "channel.acceleration_playout_steps",
                    format!("is {k} but the channel's lag reaches {lag} steps; give at least {lag} (a sample must have arrived to be played out)"),
                ));
            }
        }
        Ok((timing, model))
    }

    /// `model = "paper"`: a delay and no `[channel.modem]`.
    fn paper_delay(&self, file: &str) -> Result<DelayModel, ScenarioError> {
        if self.modem.is_some() {
            return Err(invalid(
                file,
                "channel.modem",
                "is set, but channel.model is \"paper\"; add model = \"modem\" to [channel] or remove [channel.modem]"
                    .into(),
            ));
        }
        self.delay.ok_or_else(|| {
            invalid(
                file,
                "channel.delay",
                "is missing; give delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 } (or kind = \"constant\", value = …), or model = \"modem\"".into(),
            )
        })
    }

    /// `model = "modem"`: `[channel.modem]`, and neither a delay nor a playout.
    fn modem_spec(&self, file: &str, n: usize, period: f64) -> Result<ModemSpec, ScenarioError> {
        let Some(m) = &self.modem else {
            return Err(invalid(
                file,
                "channel.modem",
                "is missing; model = \"modem\" needs [channel.modem] (max_range, bit_rate, frame_bytes, mac; docs/model.md)".into(),
            ));
        };
        if self.delay.is_some() {
            return Err(invalid(
                file,
                "channel.delay",
                "is set, but the modem channel derives its delay from the MAC (one to two cycles, docs/model.md); remove it".into(),
            ));
        }
        if self.acceleration_playout_steps.is_some() {
            return Err(invalid(
                file,
                "channel.acceleration_playout_steps",
                "is set, but a modem frame carries one epoch's sample, not the history a playout needs; remove it"
                    .into(),
            ));
        }
        m.check(file, n, period)
    }
}

/// The delay's values are finite and ≥ 0; the key that sets its largest value.
fn check_delay(file: &str, delay: &DelayModel) -> Result<&'static str, ScenarioError> {
    Ok(match *delay {
        DelayModel::AbsSine { amplitude, angular_rate } => {
            non_negative(file, "channel.delay.amplitude", amplitude)?;
            non_negative(file, "channel.delay.angular_rate", angular_rate)?;
            "channel.delay.amplitude"
        }
        DelayModel::Constant { value } => {
            non_negative(file, "channel.delay.value", value)?;
            "channel.delay.value"
        }
        DelayModel::Epoch { .. } => "channel.modem.mac",
    })
}

/// Every vehicle's packets are kept for the largest lag (or the playout) in the channel,
/// and each follower keeps its own: 2N + 1 histories of that length + 2, together at
/// most `MAX_HISTORY_PACKETS`.
fn check_history(
    file: &str,
    delay: &DelayModel,
    delay_key: &str,
    playout: Option<u64>,
    n: usize,
    period: f64,
) -> Result<(), ScenarioError> {
    let histories = 2 * n as u64 + 1;
    let longest_history = limits::MAX_HISTORY_PACKETS / histories - 2;
    // As `ChannelTiming::history_len` counts it, in floats: a cast would saturate.
    let lag = (delay.max() / period).ceil();
    if lag > longest_history as f64 {
        return Err(invalid(
            file,
            delay_key,
            format!(
                "is {} s: a lag of up to {lag:e} steps of {period} s, but the {histories} packet histories of {n} followers may hold at most {} packets together, i.e. {longest_history} steps ({} s) of delay; shorten the delay or lengthen run.control_period",
                delay.max(),
                limits::MAX_HISTORY_PACKETS,
                longest_history as f64 * period
            ),
        ));
    }
    match playout {
        Some(k) if k > longest_history => Err(invalid(
            file,
            "channel.acceleration_playout_steps",
            format!(
                "is {k}, but the {histories} packet histories of {n} followers may hold at most {} packets together, i.e. a playout of at most {longest_history} steps",
                limits::MAX_HISTORY_PACKETS
            ),
        )),
        _ => Ok(()),
    }
}

/// Here rather than in `crate::channel`, so that the channel does not import the
/// scenario (which imports the channel's types).
impl AcousticChannel {
    /// The scenario's channel: the paper's, or its modems listening over the union graph.
    pub fn for_scenario(s: &Scenario) -> Self {
        let channel = Self::new(s.channel, s.vehicles());
        match (&s.channel_model, s.channel.cycle_steps()) {
            (ChannelModel::Modem(spec), Some(c)) => channel.with_modems(ModemChannel::new(
                spec.clone(),
                s.run.control_period,
                c,
                s.topology.union.clone(),
                s.run.seed,
            )),
            _ => channel,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(text: &str) -> Result<(ChannelTiming, ChannelModel), ScenarioError> {
        toml::from_str::<RawChannel>(text).unwrap().check("s.toml", 4, 0.05)
    }

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    const PAPER: &str = "delay = { kind = \"abs-sine\", amplitude = 0.8, angular_rate = 1.0 }\n";
    const MODEM: &str = "model = \"modem\"\n[modem]\nmax_range = 2000.0\nbit_rate = 520.0\nframe_bytes = 192\n\
                         mac = { kind = \"tdma\", slot = 4.0, guard = 0.75 }\n";

    #[test]
    fn the_papers_channel_keeps_its_delay() {
        let (t, m) = check(PAPER).unwrap();
        assert_eq!(m, ChannelModel::Paper);
        assert_eq!(t.delay, DelayModel::AbsSine { amplitude: 0.8, angular_rate: 1.0 });
        // 0.8 s / 0.05 s = 16 steps: a playout of 16 is enough, 15 is not.
        assert!(check(&format!("{PAPER}acceleration_playout_steps = 16")).is_ok());
        let e = check(&format!("{PAPER}acceleration_playout_steps = 15")).unwrap_err();
        assert_eq!(key_of(e), "channel.acceleration_playout_steps");
    }

    #[test]
    fn the_modem_channel_derives_its_delay() {
        let (t, m) = check(MODEM).unwrap();
        // Five slots of 4 s (order 0..=4 by default): a 20 s cycle, 400 steps.
        assert_eq!((t.delay, t.cycle_steps()), (DelayModel::Epoch { cycle: 20.0 }, Some(400)));
        assert_eq!(m.modem().map(|m| m.order.len()), Some(5));
    }

    #[test]
    fn mixed_descriptions_name_the_key_to_remove() {
        assert_eq!(key_of(check("").unwrap_err()), "channel.delay");
        assert_eq!(key_of(check(&MODEM.replace("model = \"modem\"\n", PAPER)).unwrap_err()), "channel.modem");
        assert_eq!(key_of(check("model = \"modem\"").unwrap_err()), "channel.modem");
        assert_eq!(key_of(check(&format!("{PAPER}{MODEM}")).unwrap_err()), "channel.delay");
        let playout = MODEM.replace("model = \"modem\"\n", "model = \"modem\"\nacceleration_playout_steps = 800\n");
        assert_eq!(key_of(check(&playout).unwrap_err()), "channel.acceleration_playout_steps");
    }

    #[test]
    fn a_delay_beyond_the_histories_is_refused() {
        // 9 histories of 4 followers hold 2 000 000 packets: ⌊2e6 / 9⌋ − 2 = 222 220
        // steps of 0.05 s, 11 111 s; 11 110 s fits, 11 112 s does not.
        let ok = "delay = { kind = \"constant\", value = 11110.0 }";
        let too_long = "delay = { kind = \"constant\", value = 11112.0 }";
        assert!(check(ok).is_ok());
        assert_eq!(key_of(check(too_long).unwrap_err()), "channel.delay.value");
        assert_eq!(key_of(check("delay = { kind = \"constant\", value = -1.0 }").unwrap_err()), "channel.delay.value");
    }
}
