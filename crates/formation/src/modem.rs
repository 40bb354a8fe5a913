//! The acoustic modem channel (`[channel] model = "modem"`, docs/model.md "The modem
//! channel"): what real modems do to the formation's messages, in place of the paper's
//! τ(t) = 0.8|sin t| and its abstract Markov chain.
//!
//! - **Propagation.** A frame sent by i at t arrives at j over [t + d/c, t + d/c + F],
//!   d the distance between i and j at the send time, c the sound speed, F the frame
//!   duration `preamble + 8·bytes / bit_rate`. Beyond `max_range` nothing arrives (and
//!   nothing interferes).
//! - **Half-duplex modems and a MAC.** TDMA: fixed slots in a fixed order of senders;
//!   a vehicle starts its frame at its slot start and must end it `guard` before the
//!   slot ends. ALOHA: every vehicle sends once per cycle at a uniformly random time.
//!   A frame is lost at a receiver that transmits during any part of its arrival
//!   (half-duplex), and two arrivals that overlap at one receiver destroy each other
//!   (collision).
//! - **Losses.** Per link a Gilbert–Elliott chain (loss probability in a good and in a
//!   bad state, a frame at a time), and optionally an SNR-based packet error:
//!   spreading + Thorp absorption against a noise level, BPSK bit errors, PER =
//!   1 − (1 − BER)^bits.
//!
//! **Epochs: why a frame carries the cycle-start state.** The certificate (and the
//! paper's law) needs every sample a receiver uses at one time to carry the same time
//! stamp: one delay τ(t) for all links. Senders of a TDMA cycle transmit at different
//! times, so each frame of cycle k carries the sender's state at the cycle's start
//! (the epoch E_k = k·cycle), and a receiver applies all the epoch-k samples it got,
//! together, from E_{k+1} to E_{k+2}: m(n) = E_{⌊n/C⌋−1} on the grid
//! ([`crate::channel::DelayModel::Epoch`]). The delay is then one sawtooth, slope 1,
//! from one to two cycles, and a link is up for a cycle exactly when its epoch frame
//! arrived before the cycle ended. The price is up to one cycle of extra age against
//! "use each sender's newest frame", which would give every link its own delay — a
//! system the single-delay certificate does not cover.
//!
//! All randomness (ALOHA send times, Gilbert–Elliott states, PER draws) comes from the
//! scenario seed's own stream ([`Stream::Channel`]), drawn in a fixed order per cycle,
//! and positions come from the vehicles' own packets: the distributed acoustic-channel
//! node, which runs this same code, gets the same fates bit for bit.

use crate::rng::{Rng, Stream};
#[cfg(test)]
use crate::topology::Link;
use crate::topology::Topology;
use serde::{Deserialize, Serialize};

/// Thorp's absorption (dB/km) at frequency `f_khz` (kHz):
/// a = 0.11 f²/(1 + f²) + 44 f²/(4100 + f²) + 2.75·10⁻⁴ f² + 0.003.
pub fn thorp_db_per_km(f_khz: f64) -> f64 {
    let f2 = f_khz * f_khz;
    0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
}

/// Complementary error function, Numerical Recipes' `erfcc` (Chebyshev fit, fractional
/// error below 1.2·10⁻⁷ everywhere): std has no erfc.
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98 + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The SNR → packet-error model (optional `[channel.modem.snr]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnrModel {
    /// Source level, dB re 1 µPa at 1 m.
    pub source_level_db: f64,
    /// Carrier frequency, kHz (Thorp's absorption is taken there).
    pub frequency_khz: f64,
    /// Noise level in the receiver's band, dB re 1 µPa.
    pub noise_level_db: f64,
    /// Signal bandwidth, Hz (Eb/N0 = SNR + 10 log₁₀(bandwidth / bit rate)).
    pub bandwidth_hz: f64,
    /// Spreading exponent k of k·10 log₁₀ d (1 cylindrical, 2 spherical, 1.5 "practical").
    #[serde(default = "practical_spreading")]
    pub spreading: f64,
}

fn practical_spreading() -> f64 {
    1.5
}

impl SnrModel {
    /// Transmission loss at `distance` m: k·10 log₁₀ d + a(f)·d/1000 (dB); 0 within 1 m.
    pub fn transmission_loss_db(&self, distance: f64) -> f64 {
        let d = distance.max(1.0);
        self.spreading * 10.0 * d.log10() + thorp_db_per_km(self.frequency_khz) * d / 1000.0
    }

    pub fn snr_db(&self, distance: f64) -> f64 {
        self.source_level_db - self.transmission_loss_db(distance) - self.noise_level_db
    }

    /// Probability that a frame of `bits` bits at `bit_rate` is lost at `distance`.
    pub fn packet_error(&self, distance: f64, bits: f64, bit_rate: f64) -> f64 {
        let ebn0 = 10f64.powf((self.snr_db(distance) + 10.0 * (self.bandwidth_hz / bit_rate).log10()) / 10.0);
        let ber = 0.5 * erfc(ebn0.sqrt());
        // 1 − (1 − BER)^bits without the cancellation of 1 − (tiny).
        -(bits * (-ber).ln_1p()).exp_m1()
    }
}

/// A Gilbert–Elliott loss chain per link, stepped once per frame sent over the link:
/// the frame is lost with `loss_good` or `loss_bad` by the current state, then the
/// state moves (good → bad with `good_to_bad`, bad → good with `bad_to_good`).
/// Long-run loss rate (q l_G + p l_B)/(p + q); with l_G = 0, l_B = 1 (Gilbert) bursts
/// of losses are geometric with mean 1/q.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GilbertElliott {
    pub good_to_bad: f64,
    pub bad_to_good: f64,
    #[serde(default)]
    pub loss_good: f64,
    #[serde(default = "one")]
    pub loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

impl GilbertElliott {
    /// Stationary probability of the bad state, p/(p + q).
    pub fn bad_fraction(&self) -> f64 {
        self.good_to_bad / (self.good_to_bad + self.bad_to_good)
    }

    /// Long-run frame loss rate.
    pub fn loss_rate(&self) -> f64 {
        let b = self.bad_fraction();
        (1.0 - b) * self.loss_good + b * self.loss_bad
    }
}

/// The medium access of the modems.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Mac {
    /// Slots of `slot` s in `order` (vehicle ids; absent: 0, 1, …, N); a frame starts at
    /// its slot's start and must end `guard` s before the slot ends.
    Tdma {
        slot: f64,
        guard: f64,
        #[serde(default)]
        order: Option<Vec<usize>>,
    },
    /// Each vehicle sends once per `cycle` s at a uniformly random time in
    /// [0, cycle − F − max_range/c] (so that a frame in range arrives within its cycle).
    Aloha { cycle: f64 },
}

/// The modem channel's settings (validated by `scenario`).
#[derive(Clone, Debug, PartialEq)]
pub struct ModemSpec {
    /// c, m/s.
    pub sound_speed: f64,
    /// m; beyond it a frame neither arrives nor interferes.
    pub max_range: f64,
    /// bit/s.
    pub bit_rate: f64,
    /// Bytes of one frame (what a vehicle sends per cycle).
    pub frame_bytes: u32,
    /// s of preamble / probe before the data.
    pub preamble: f64,
    pub mac: Mac,
    /// The TDMA order of senders (resolved: every vehicle at most once).
    pub order: Vec<usize>,
    pub loss: Option<GilbertElliott>,
    pub snr: Option<SnrModel>,
    /// m added to the formation's largest slot-to-slot distance to bound the vehicles'
    /// separation for the certificate (certify derives the delay from it).
    pub separation_margin: f64,
}

impl ModemSpec {
    /// F = preamble + 8·bytes / bit rate (s).
    pub fn frame_duration(&self) -> f64 {
        self.preamble + 8.0 * self.frame_bytes as f64 / self.bit_rate
    }

    /// The cycle in which every vehicle sends once (s).
    pub fn cycle(&self) -> f64 {
        match &self.mac {
            Mac::Tdma { slot, .. } => *slot * self.order.len() as f64,
            Mac::Aloha { cycle } => *cycle,
        }
    }

    /// The latest offset into its cycle at which a frame in range still arrives in the
    /// cycle (TDMA: the last slot's start + F + max_range/c must fit; ALOHA: the window).
    pub fn aloha_window(&self) -> f64 {
        self.cycle() - self.frame_duration() - self.max_range / self.sound_speed
    }
}

/// What became of one frame on one link of the listening graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fate {
    Delivered,
    /// Farther than `max_range`.
    OutOfRange,
    /// The receiver was transmitting during the arrival.
    HalfDuplex,
    /// Another arrival overlapped it at the receiver.
    Collision,
    /// It would end after its cycle (the receiver applies the epoch's samples then).
    Late,
    /// Lost to the SNR packet-error model.
    Noise,
    /// Lost to the Gilbert–Elliott chain.
    Burst,
}

impl Fate {
    pub const ALL: [Fate; 7] =
        [Fate::Delivered, Fate::OutOfRange, Fate::HalfDuplex, Fate::Collision, Fate::Late, Fate::Noise, Fate::Burst];

    pub fn name(self) -> &'static str {
        match self {
            Fate::Delivered => "delivered",
            Fate::OutOfRange => "range",
            Fate::HalfDuplex => "half-duplex",
            Fate::Collision => "collision",
            Fate::Late => "late",
            Fate::Noise => "noise",
            Fate::Burst => "burst",
        }
    }
}

/// One frame over one link of the listening graph in one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub cycle: u64,
    pub from: usize,
    pub to: usize,
    /// Transmission start (s, run time) and arrival start at the receiver (+ d/c).
    pub sent_at: f64,
    pub arrives_at: f64,
    pub distance: f64,
    pub fate: Fate,
}

/// Per link of the listening graph: frames sent and what became of them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkStats {
    pub from: usize,
    pub to: usize,
    pub sent: u64,
    pub delivered: u64,
    pub out_of_range: u64,
    pub half_duplex: u64,
    pub collision: u64,
    pub late: u64,
    pub noise: u64,
    pub burst: u64,
}

impl LinkStats {
    fn count(&mut self, fate: Fate) {
        self.sent += 1;
        *match fate {
            Fate::Delivered => &mut self.delivered,
            Fate::OutOfRange => &mut self.out_of_range,
            Fate::HalfDuplex => &mut self.half_duplex,
            Fate::Collision => &mut self.collision,
            Fate::Late => &mut self.late,
            Fate::Noise => &mut self.noise,
            Fate::Burst => &mut self.burst,
        } += 1;
    }

    /// Frames lost to any cause.
    pub fn lost(&self) -> u64 {
        self.sent - self.delivered
    }
}

/// A markdown table of the link statistics (the run summary's).
pub fn stats_markdown(stats: &[LinkStats]) -> String {
    use std::fmt::Write;
    let mut out = String::from(
        "| link | sent | delivered | lost: range | half-duplex | collision | late | noise | burst |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in stats {
        let _ = writeln!(
            out,
            "| {}→{} | {} | {} ({:.1} %) | {} | {} | {} | {} | {} | {} |",
            s.from,
            s.to,
            s.sent,
            s.delivered,
            if s.sent > 0 { 100.0 * s.delivered as f64 / s.sent as f64 } else { 0.0 },
            s.out_of_range,
            s.half_duplex,
            s.collision,
            s.late,
            s.noise,
            s.burst
        );
    }
    out
}

/// Which of the intervals [start, end) overlap another one: sorted by start, each is
/// compared with those that start before it ends (exact for any lengths; touching
/// intervals do not overlap). The modem channel's collision rule; the ALOHA tests
/// check it against G·e^(−G) and G·e^(−2G).
pub fn collisions(intervals: &[(f64, f64)]) -> Vec<bool> {
    let mut order: Vec<usize> = (0..intervals.len()).collect();
    order.sort_by(|&a, &b| intervals[a].0.total_cmp(&intervals[b].0).then(a.cmp(&b)));
    let mut hit = vec![false; intervals.len()];
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            if intervals[j].0 >= intervals[i].1 {
                break;
            }
            hit[i] = true;
            hit[j] = true;
        }
    }
    hit
}

fn overlaps(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 < b.1 && b.0 < a.1
}

/// The modem channel of a run: the per-link chains, the links up in the current cycle,
/// the statistics, and the frames of the last resolved cycle.
#[derive(Clone, Debug)]
pub struct ModemChannel {
    spec: ModemSpec,
    period: f64,
    /// Control steps per cycle C.
    cycle_steps: u64,
    vehicles: usize,
    listening: Topology,
    rng: Rng,
    /// Gilbert–Elliott state per listening link: true = bad.
    bad: Vec<bool>,
    up: Topology,
    stats: Vec<LinkStats>,
    frames: Vec<Frame>,
    resolved: Option<u64>,
}

impl ModemChannel {
    /// `listening`: the links whose frames the law uses (the scenario's union graph);
    /// `cycle_steps`: C = cycle / control period (an integer, checked by `scenario`).
    pub fn new(spec: ModemSpec, period: f64, cycle_steps: u64, listening: Topology, seed: u64) -> Self {
        let mut rng = Rng::new(seed, Stream::Channel);
        // Each chain starts in its stationary distribution, so the loss rate is the
        // long-run one from the first frame on.
        let bad = listening.links.iter().map(|_| spec.loss.is_some_and(|g| rng.uniform() < g.bad_fraction())).collect();
        let stats =
            listening.links.iter().map(|l| LinkStats { from: l.from, to: l.to, ..LinkStats::default() }).collect();
        let vehicles = listening.followers + 1;
        let up = Topology { followers: listening.followers, links: Vec::new() };
        Self { spec, period, cycle_steps, vehicles, listening, rng, bad, up, stats, frames: Vec::new(), resolved: None }
    }

    pub fn spec(&self) -> &ModemSpec {
        &self.spec
    }

    /// The links whose epoch frame of the last resolved cycle arrived: up until the
    /// next cycle is resolved.
    pub fn links_up(&self) -> &Topology {
        &self.up
    }

    pub fn stats(&self) -> &[LinkStats] {
        &self.stats
    }

    /// The listening links' frames of the last resolved cycle.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// Each vehicle's transmission in cycle k: (sender, start time), in id order.
    fn transmissions(&mut self, k: u64) -> Vec<(usize, f64)> {
        let epoch = (k * self.cycle_steps) as f64 * self.period;
        match &self.spec.mac {
            Mac::Tdma { slot, .. } => {
                let slot = *slot;
                let mut tx: Vec<(usize, f64)> =
                    self.spec.order.iter().enumerate().map(|(i, &v)| (v, epoch + i as f64 * slot)).collect();
                tx.sort_by_key(|&(v, _)| v);
                tx
            }
            Mac::Aloha { .. } => {
                let window = self.spec.aloha_window();
                (0..self.vehicles).map(|v| (v, epoch + self.rng.range(0.0, window))).collect()
            }
        }
    }

    /// At step n: when n starts a cycle (n = (k + 1)·C), decides the fate of every
    /// frame of cycle k and sets the links up for cycle k + 1. `position(v, step)` is
    /// vehicle v's (x, y, z) at a control step (its packet), `None` if it sent none then
    /// (it then neither transmits nor receives). Idempotent per step.
    pub fn begin_step(&mut self, n: u64, position: impl Fn(usize, u64) -> Option<[f64; 3]>) {
        if n == 0 || n % self.cycle_steps != 0 || self.resolved == Some(n) {
            return;
        }
        self.resolved = Some(n);
        let k = n / self.cycle_steps - 1;
        let f = self.spec.frame_duration();
        let c = self.spec.sound_speed;
        let end_of_cycle = n as f64 * self.period;
        let epoch_step = k * self.cycle_steps;
        let epoch = epoch_step as f64 * self.period;
        // Transmissions (the draws of ALOHA come first, in id order).
        let sends = self.transmissions(k);
        let sender_pos: Vec<Option<(f64, [f64; 3])>> = {
            let mut v = vec![None; self.vehicles];
            for &(s, t) in &sends {
                let step = epoch_step + (((t - epoch) / self.period) + 1e-9).floor() as u64;
                v[s] = position(s, step.min(n - 1)).map(|p| (t, p));
            }
            v
        };
        // Receiver positions at each sender's send time: both ends "at the send time".
        let distance = |s: usize, r: usize, t: f64| -> Option<f64> {
            let step = epoch_step + (((t - epoch) / self.period) + 1e-9).floor() as u64;
            let (_, ps) = sender_pos[s]?;
            let pr = position(r, step.min(n - 1))?;
            Some(((ps[0] - pr[0]).powi(2) + (ps[1] - pr[1]).powi(2) + (ps[2] - pr[2]).powi(2)).sqrt())
        };
        // Arrivals at every receiver from every sender in range (interferers included).
        let mut arrivals: Vec<Vec<(usize, f64, f64, f64)>> = vec![Vec::new(); self.vehicles];
        for s in 0..self.vehicles {
            let Some((t, _)) = sender_pos[s] else { continue };
            for (r, list) in arrivals.iter_mut().enumerate() {
                if r == s {
                    continue;
                }
                if let Some(d) = distance(s, r, t) {
                    if d <= self.spec.max_range {
                        list.push((s, t, t + d / c, d));
                    }
                }
            }
        }
        let collided: Vec<Vec<bool>> = arrivals
            .iter()
            .map(|list| collisions(&list.iter().map(|&(_, _, a, _)| (a, a + f)).collect::<Vec<_>>()))
            .collect();
        // The listening links' fates; the random draws in link order, every link whose
        // sender transmitted, whatever the other causes (so the stream does not depend
        // on them).
        self.frames.clear();
        let mut up = Vec::new();
        let bits = 8.0 * self.spec.frame_bytes as f64;
        for (idx, link) in self.listening.links.iter().enumerate() {
            let Some((t, _)) = sender_pos[link.from] else { continue };
            let noise_draw = self.spec.snr.map(|_| self.rng.uniform());
            let burst = match self.spec.loss {
                Some(g) => {
                    let bad = self.bad[idx];
                    let lost = self.rng.uniform() < if bad { g.loss_bad } else { g.loss_good };
                    let flip = self.rng.uniform() < if bad { g.bad_to_good } else { g.good_to_bad };
                    self.bad[idx] = bad != flip;
                    lost
                }
                None => false,
            };
            let receiver_alive = position(link.to, epoch_step).is_some();
            let d = distance(link.from, link.to, t);
            let (fate, arrives_at, dist) = match d {
                None => continue,
                Some(_) if !receiver_alive => continue,
                Some(d) if d > self.spec.max_range => (Fate::OutOfRange, t + d / c, d),
                Some(d) => {
                    let a = t + d / c;
                    let arrival = (a, a + f);
                    let own = sender_pos[link.to].map(|(tr, _)| (tr, tr + f));
                    let pos = arrivals[link.to].iter().position(|&(s, ..)| s == link.from).expect("in range");
                    let fate = if own.is_some_and(|o| overlaps(o, arrival)) {
                        Fate::HalfDuplex
                    } else if collided[link.to][pos] {
                        Fate::Collision
                    } else if arrival.1 > end_of_cycle + 1e-9 {
                        Fate::Late
                    } else if noise_draw
                        .zip(self.spec.snr)
                        .is_some_and(|(u, m)| u < m.packet_error(d, bits, self.spec.bit_rate))
                    {
                        Fate::Noise
                    } else if burst {
                        Fate::Burst
                    } else {
                        Fate::Delivered
                    };
                    (fate, a, d)
                }
            };
            self.stats[idx].count(fate);
            self.frames.push(Frame {
                cycle: k,
                from: link.from,
                to: link.to,
                sent_at: t,
                arrives_at,
                distance: dist,
                fate,
            });
            if fate == Fate::Delivered {
                up.push(*link);
            }
        }
        self.up = Topology { followers: self.listening.followers, links: up };
    }

    /// The transmission interval of every sender of cycle k as the MAC scheduled it
    /// (TDMA: deterministic; for the tests of the slot discipline).
    pub fn tdma_slot(&self, vehicle: usize, k: u64) -> Option<(f64, f64)> {
        let Mac::Tdma { slot, .. } = self.spec.mac else { return None };
        let i = self.spec.order.iter().position(|&v| v == vehicle)?;
        let start = (k * self.cycle_steps) as f64 * self.period + i as f64 * slot;
        Some((start, start + slot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(mac: Mac, vehicles: usize) -> ModemSpec {
        ModemSpec {
            sound_speed: 1500.0,
            max_range: 2000.0,
            bit_rate: 500.0,
            frame_bytes: 64,
            preamble: 0.3,
            mac,
            order: (0..vehicles).collect(),
            loss: None,
            snr: None,
            separation_margin: 0.0,
        }
    }

    fn all_to_all(followers: usize) -> Topology {
        let mut links = Vec::new();
        for to in 1..=followers {
            for from in 0..=followers {
                if from != to {
                    links.push(Link { from, to, weight: 1.0 });
                }
            }
        }
        Topology { followers, links }
    }

    #[test]
    fn thorp_matches_its_closed_form_values() {
        // The reference values (Thorp 1967 as in Stojanovic's survey).
        assert!((thorp_db_per_km(10.0) - 1.19).abs() < 0.005, "{}", thorp_db_per_km(10.0));
        assert!((thorp_db_per_km(20.0) - 4.13).abs() < 0.005, "{}", thorp_db_per_km(20.0));
        // By hand at 1 kHz: 0.11/2 + 44/4101 + 2.75e-4 + 0.003 = 0.069004…
        assert!((thorp_db_per_km(1.0) - (0.055 + 44.0 / 4101.0 + 2.75e-4 + 0.003)).abs() < 1e-15);
    }

    #[test]
    fn erfc_against_known_values() {
        // Abramowitz & Stegun table values.
        for (x, want) in [
            (0.0, 1.0),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_1),
            (2.0, 0.004_677_734_981_047_266),
            (-1.0, 1.842_700_792_949_715),
        ] {
            assert!(((erfc(x) - want) / want).abs() < 1.2e-7, "erfc({x}) = {} vs {want}", erfc(x));
        }
    }

    #[test]
    fn packet_error_is_smooth_and_monotone_in_range() {
        let m = SnrModel {
            source_level_db: 185.0,
            frequency_khz: 25.0,
            noise_level_db: 100.0,
            bandwidth_hz: 5000.0,
            spreading: 1.5,
        };
        // Transmission loss by hand at 1 km: 1.5·30 + a(25)·1 dB.
        assert!((m.transmission_loss_db(1000.0) - (45.0 + thorp_db_per_km(25.0))).abs() < 1e-12);
        let per: Vec<f64> = (1..=60).map(|k| m.packet_error(k as f64 * 100.0, 512.0, 500.0)).collect();
        assert!(per.windows(2).all(|w| w[1] >= w[0]), "{per:?}");
        assert!(per[0] < 1e-6 && per[59] > 0.99, "{} {}", per[0], per[59]);
        // One bit at Eb/N0 = 0 dB: BER = erfc(1)/2.
        let z = SnrModel {
            source_level_db: 0.0,
            frequency_khz: 0.0,
            noise_level_db: -m.spreading * 10.0 * 10f64.log10() - 0.003 * 0.01,
            bandwidth_hz: 1.0,
            spreading: 1.5,
        };
        assert!((z.packet_error(10.0, 1.0, 1.0) - 0.5 * erfc(1.0)).abs() < 1e-9);
    }

    #[test]
    fn delivery_age_is_distance_over_c_plus_frame_time() {
        // Hand-built geometry, standing still: leader at the origin, followers 300 m
        // north, 400 m east and 200 m deeper. TDMA slots of 2 s for a 1.324 s frame.
        let pos = [[0.0, 0.0, 0.0], [300.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 200.0]];
        let s = spec(Mac::Tdma { slot: 2.0, guard: 0.6, order: None }, 4);
        let f = s.frame_duration();
        assert!((f - (0.3 + 512.0 / 500.0)).abs() < 1e-15);
        let mut m = ModemChannel::new(s, 0.05, 160, all_to_all(3), 7);
        m.begin_step(160, |v, _| Some(pos[v]));
        assert_eq!(m.frames().len(), 9);
        for fr in m.frames() {
            let d = (0..3).map(|i| (pos[fr.from][i] - pos[fr.to][i]).powi(2)).sum::<f64>().sqrt();
            assert!((fr.distance - d).abs() < 1e-9);
            assert!(((fr.arrives_at + f) - fr.sent_at - (d / 1500.0 + f)).abs() < 1e-9, "{fr:?}");
            assert!((fr.sent_at - 2.0 * fr.from as f64).abs() < 1e-12, "slot start of {}", fr.from);
            assert_eq!(fr.fate, Fate::Delivered, "{fr:?}");
        }
        assert_eq!(m.links_up().links.len(), 9);
        // Not a cycle boundary: nothing changes; the same boundary twice: idempotent.
        m.begin_step(161, |_, _| None);
        m.begin_step(160, |_, _| None);
        assert_eq!(m.links_up().links.len(), 9);
        assert_eq!(m.stats().iter().map(|s| s.sent).sum::<u64>(), 9);
    }

    #[test]
    fn range_limit_and_half_duplex_and_late_frames() {
        // Slots of 1 s for a frame of 0.8 s with no guard: vehicle 1 at 750 m from 0
        // hears 0's frame over [0.5, 1.3), into its own slot [1, 1.8): lost to
        // half-duplex. Vehicle 2 at 2800 m: out of range of 0 (and of 1, so no
        // interferer there). Vehicle 3 sends in the last slot, at 3 s, to 1 at 650 m:
        // the arrival [3.433, 4.233) ends after the 4 s cycle: late.
        let mut s = spec(Mac::Tdma { slot: 1.0, guard: 0.0, order: None }, 4);
        s.preamble = 0.0;
        s.bit_rate = 640.0; // 64 B in 0.8 s
        s.max_range = 2000.0;
        let pos = [[0.0, 0.0, 0.0], [750.0, 0.0, 0.0], [2800.0, 0.0, 0.0], [1400.0, 0.0, 0.0]];
        let topo = Topology {
            followers: 3,
            links: vec![
                Link { from: 0, to: 1, weight: 1.0 },
                Link { from: 0, to: 2, weight: 1.0 },
                Link { from: 3, to: 1, weight: 1.0 },
            ],
        };
        let mut m = ModemChannel::new(s, 0.05, 80, topo, 1);
        m.begin_step(80, |v, _| Some(pos[v]));
        let fates: Vec<Fate> = m.frames().iter().map(|f| f.fate).collect();
        assert_eq!(fates, vec![Fate::HalfDuplex, Fate::OutOfRange, Fate::Late]);
        assert!(m.links_up().links.is_empty());
        let st = m.stats();
        assert_eq!((st[0].half_duplex, st[1].out_of_range, st[2].late), (1, 1, 1));
    }

    #[test]
    fn collisions_are_exact_for_any_lengths() {
        let iv = [(0.0, 1.0), (1.0, 2.0), (1.5, 1.6), (5.0, 9.0), (8.9, 9.5), (10.0, 11.0), (3.0, 3.2), (2.9, 10.0)];
        let hit = collisions(&iv);
        // Brute force over all pairs.
        for i in 0..iv.len() {
            let want = (0..iv.len()).any(|j| j != i && overlaps(iv[i], iv[j]));
            assert_eq!(hit[i], want, "interval {i}");
        }
    }

    #[test]
    fn slotted_aloha_throughput_is_g_exp_minus_g() {
        // 2·10⁵ slots of length 1; Poisson(G) frames per slot; a slot succeeds iff one
        // frame is in it. Frames in one slot share [k, k + 1): the collision rule.
        let mut rng = Rng::new(11, Stream::Channel);
        for g in [0.5, 1.0, 2.0] {
            let slots = 200_000u64;
            let mut frames = Vec::new();
            for k in 0..slots {
                // Poisson by inversion of the exponential inter-arrival within the slot.
                let mut t = rng.exponential(g);
                while t < 1.0 {
                    frames.push((k as f64, k as f64 + 1.0));
                    t += rng.exponential(g);
                }
            }
            let ok = collisions(&frames).iter().filter(|c| !**c).count() as f64 / slots as f64;
            let want = g * (-g).exp();
            assert!(((ok - want) / want).abs() < 0.02, "G = {g}: {ok} vs {want}");
        }
    }

    #[test]
    fn pure_aloha_throughput_is_g_exp_minus_2g() {
        // Poisson arrivals of rate G per frame time over 10⁶ frame times.
        let mut rng = Rng::new(12, Stream::Channel);
        for g in [0.5, 1.0, 2.0] {
            let horizon = 1_000_000.0;
            let mut frames = Vec::new();
            let mut t = rng.exponential(g);
            while t < horizon {
                frames.push((t, t + 1.0));
                t += rng.exponential(g);
            }
            let ok = collisions(&frames).iter().filter(|c| !**c).count() as f64 / horizon;
            let want = g * (-2.0 * g).exp();
            assert!(((ok - want) / want).abs() < 0.02, "G = {g}: {ok} vs {want}");
        }
    }

    #[test]
    fn gilbert_elliott_loss_rate_and_burst_length_match_closed_forms() {
        // One link, close range, TDMA; the chain steps once per cycle (one frame).
        let run = |g: GilbertElliott, cycles: u64| {
            let mut s = spec(Mac::Tdma { slot: 2.0, guard: 0.0, order: None }, 2);
            s.loss = Some(g);
            let topo = Topology { followers: 1, links: vec![Link { from: 0, to: 1, weight: 1.0 }] };
            let mut m = ModemChannel::new(s, 0.05, 80, topo, 99);
            let mut lost = Vec::new();
            for k in 1..=cycles {
                m.begin_step(80 * k, |v, _| Some([10.0 * v as f64, 0.0, 0.0]));
                lost.push(m.frames()[0].fate == Fate::Burst);
            }
            lost
        };
        let gilbert = GilbertElliott { good_to_bad: 0.05, bad_to_good: 0.25, loss_good: 0.0, loss_bad: 1.0 };
        let lost = run(gilbert, 1_000_000);
        let rate = lost.iter().filter(|l| **l).count() as f64 / lost.len() as f64;
        assert!(((rate - gilbert.loss_rate()) / gilbert.loss_rate()).abs() < 0.02, "{rate} vs {}", gilbert.loss_rate());
        let mut bursts = Vec::new();
        let mut len = 0u64;
        for &l in &lost {
            if l {
                len += 1;
            } else if len > 0 {
                bursts.push(len);
                len = 0;
            }
        }
        let mean = bursts.iter().sum::<u64>() as f64 / bursts.len() as f64;
        assert!((mean - 4.0).abs() / 4.0 < 0.02, "mean burst {mean} vs 1/q = 4");
        // Elliott: losses in both states; the loss rate (q l_G + p l_B)/(p + q).
        let ge = GilbertElliott { good_to_bad: 0.02, bad_to_good: 0.1, loss_good: 0.05, loss_bad: 0.6 };
        let lost = run(ge, 1_000_000);
        let rate = lost.iter().filter(|l| **l).count() as f64 / lost.len() as f64;
        let want = (0.1 * 0.05 + 0.02 * 0.6) / 0.12;
        assert!((ge.loss_rate() - want).abs() < 1e-15);
        assert!(((rate - want) / want).abs() < 0.02, "{rate} vs {want}");
    }

    #[test]
    fn tdma_never_sends_outside_its_slot_nor_delivers_to_a_transmitting_receiver() {
        // Five vehicles on a slowly moving line, 50 cycles; every delivered frame's
        // arrival is outside the receiver's own transmission, every send in its slot.
        let s = spec(Mac::Tdma { slot: 2.0, guard: 0.6, order: Some(vec![3, 0, 4, 1, 2]) }, 5);
        let f = s.frame_duration();
        let order = vec![3, 0, 4, 1, 2];
        let mut m = ModemChannel::new(ModemSpec { order: order.clone(), ..s }, 0.05, 200, all_to_all(4), 5);
        let pos = |v: usize, step: u64| Some([100.0 * v as f64 + 0.02 * step as f64, 30.0 * (v as f64).sin(), 5.0]);
        let mut delivered = 0;
        for k in 1..=50u64 {
            m.begin_step(200 * k, pos);
            for fr in m.frames() {
                let (a, b) = m.tdma_slot(fr.from, k - 1).unwrap();
                assert!(fr.sent_at >= a - 1e-12 && fr.sent_at + f <= b - 0.6 + 1e-12, "{fr:?} outside [{a}, {b})");
                if fr.fate == Fate::Delivered {
                    delivered += 1;
                    let (ra, _) = m.tdma_slot(fr.to, k - 1).unwrap();
                    assert!(!overlaps((ra, ra + f), (fr.arrives_at, fr.arrives_at + f)), "{fr:?}");
                }
            }
        }
        assert_eq!(delivered, 50 * 16);
    }
}
