//! Checks on what reaches the formation from outside its own process: packets
//! (η, η̇, η̈ of one vehicle at one step) and the delivery lists the acoustic channel
//! hands a receiver. A distributed node runs these before anything reaches
//! [`crate::sim::Agent::step`] or [`crate::channel::AcousticChannel::push`]; the
//! in-process run never fails them (tested on the shipped scenarios).
//!
//! Three kinds of check, from cheap to strong:
//! 1. shape — vehicle indices in range, finite numbers, bounded list lengths;
//! 2. physics — |η|, |η̇|, |η̈| within [`PhysicalBounds`], and a packet continuing the
//!    sender's previous one: with |η̈| ≤ a on [t_p, t_q], Taylor's bound gives
//!    |η_q − η_p − (t_q − t_p) η̇_p| ≤ a (t_q − t_p)² / 2 and |η̇_q − η̇_p| ≤ a (t_q − t_p);
//! 3. protocol — a receiver's list at step n holds exactly one delivery per link into it
//!    of the topology in force, each of the sender's step m(n), with that link's weight
//!    (`channel` docs); the very first packet of a vehicle is its initial state.
//!
//! What these checks cannot see: a forged value that is itself plausible (within the
//! continuity bound of the true one). Authenticity is the middleware's job (DDS
//! Security, docs/security.md); these checks keep a stray or hostile message from
//! crashing a node or silently steering it far off.

use crate::channel::{ChannelTiming, Delivery, Packet};
use crate::topology::Topology;
use crate::{wrap_angle, Vector5};

/// Outer bounds no genuine state of these vehicles reaches, with a wide margin: in the
/// shipped scenarios the vehicles reach at most 1.05 m/s, 0.12 rad/s, 0.23 m/s² and
/// 0.09 rad/s² (crates/formation/tests/validation.rs asserts a margin of at least 10).
/// The tighter the acceleration bound, the smaller a forged jump that passes the
/// continuity check: a·T²/2 = 6 mm over one 0.05 s step with a = 5 m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalBounds {
    /// |x|, |y|, |z| (m).
    pub position: f64,
    /// |ψ| (rad): heading is integrated, not wrapped, so it may wind up over a long run.
    pub heading: f64,
    /// |θ| (rad): the 5-DOF kinematics is singular at ±π/2.
    pub pitch: f64,
    /// Linear world-frame rates |ẋ|, |ẏ|, |ż| (m/s).
    pub speed: f64,
    /// Angular rates |θ̇|, |ψ̇| (rad/s).
    pub angular_rate: f64,
    /// Linear accelerations (m/s²), also the Taylor bound between packets.
    pub acceleration: f64,
    /// Angular accelerations (rad/s²), likewise.
    pub angular_acceleration: f64,
}

impl Default for PhysicalBounds {
    fn default() -> Self {
        Self {
            position: 1.0e7,
            heading: 1.0e6,
            pitch: std::f64::consts::FRAC_PI_2,
            speed: 10.5,
            angular_rate: 2.0,
            acceleration: 5.0,
            angular_acceleration: 2.0,
        }
    }
}

/// Why a packet or a delivery list was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Refusal {
    /// A vehicle index outside the formation (or not the one expected there).
    UnknownVehicle,
    /// NaN or infinity.
    NotFinite,
    /// Finite but beyond [`PhysicalBounds`].
    OutOfBounds,
    /// Does not continue the sender's previous packet (Taylor bound), or a repeated
    /// step with other values.
    Discontinuous,
    /// A first packet that is not the sender's initial state.
    NotInitialState,
    /// A delivery list that is not the one the topology and the delay prescribe: a
    /// missing, extra or repeated link, a wrong weight, a wrong delivered step, or a
    /// topology number that is not the one in force.
    WrongDeliveries,
}

impl Refusal {
    pub const ALL: [Refusal; 6] = [
        Refusal::UnknownVehicle,
        Refusal::NotFinite,
        Refusal::OutOfBounds,
        Refusal::Discontinuous,
        Refusal::NotInitialState,
        Refusal::WrongDeliveries,
    ];

    pub fn describe(self) -> &'static str {
        match self {
            Refusal::UnknownVehicle => "vehicle index not in the formation (or not the expected one)",
            Refusal::NotFinite => "NaN or infinite value",
            Refusal::OutOfBounds => "value beyond the physical bounds",
            Refusal::Discontinuous => "state does not continue the sender's previous packet",
            Refusal::NotInitialState => "first packet is not the sender's initial state",
            Refusal::WrongDeliveries => "delivery list differs from what the topology and delay prescribe",
        }
    }

    pub fn index(self) -> usize {
        Refusal::ALL.iter().position(|&r| r == self).expect("listed")
    }
}

fn finite(v: &Vector5) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl PhysicalBounds {
    /// The bounds for a scenario: the defaults, widened where the scenario itself allows
    /// more (initial ranges, the leader's path, the hull's speed and thrust over a long
    /// run), so that no state the scenario can produce is refused. Each widening keeps a
    /// margin over the scenario's own scale: 10× for sizes, 2× for speeds and the
    /// acceleration (physical ceilings: the hull's top speed, thrust against drag; the
    /// acceleration bound also sets the continuity tolerance).
    pub fn for_scenario(s: &crate::scenario::Scenario) -> Self {
        let d = Self::default();
        let i = &s.initial;
        let path = &s.leader.path;
        let abs_max = |r: &[f64; 2]| r[0].abs().max(r[1].abs());
        let duration = s.run.duration;
        let v_max = s.hull.top_speed.max(path.speed() + path.dive_rate.abs()).max(abs_max(&i.surge));
        let w = path.angular_rate.abs();
        let angular_rate = d.angular_rate.max(10.0 * w);
        let reach = abs_max(&i.north).max(abs_max(&i.east)).max(abs_max(&i.depth)) + path.radius.abs();
        // Thrust, net weight and quadratic drag at the fastest speed the scenario starts
        // or drives at, over the dry mass (added mass only lowers it).
        let h = &s.hull;
        let drag = h.max_thrust * (v_max / h.top_speed).powi(2);
        let net_weight = (h.mass * h.gravity * (1.0 - h.buoyancy_ratio)).abs();
        let thrust_acceleration = (h.max_thrust + drag + net_weight) / h.mass;
        Self {
            position: d.position.max(10.0 * (reach + (path.dive_rate.abs() + v_max) * duration)),
            heading: d
                .heading
                .max(10.0 * (abs_max(&i.heading_deg).to_radians() + std::f64::consts::PI + angular_rate * duration)),
            pitch: d.pitch,
            speed: d.speed.max(2.0 * v_max),
            angular_rate,
            acceleration: d.acceleration.max(2.0 * thrust_acceleration).max(10.0 * path.radius.abs() * w * w),
            angular_acceleration: d.angular_acceleration,
        }
    }

    /// Shape and bounds of one packet of a formation of `vehicles`.
    pub fn check_packet(&self, p: &Packet, vehicles: usize) -> Result<(), Refusal> {
        if p.sender >= vehicles {
            return Err(Refusal::UnknownVehicle);
        }
        if !(finite(&p.eta) && finite(&p.eta_dot) && finite(&p.eta_ddot)) {
            return Err(Refusal::NotFinite);
        }
        let within = |v: &Vector5, lin: f64, ang: f64| {
            v.iter().take(3).all(|x| x.abs() <= lin) && v[3].abs() <= ang && v[4].abs() <= ang
        };
        let pose_ok = p.eta.iter().take(3).all(|x| x.abs() <= self.position)
            && p.eta[3].abs() <= self.pitch
            && p.eta[4].abs() <= self.heading;
        if !pose_ok
            || !within(&p.eta_dot, self.speed, self.angular_rate)
            || !within(&p.eta_ddot, self.acceleration, self.angular_acceleration)
        {
            return Err(Refusal::OutOfBounds);
        }
        Ok(())
    }

    /// Does `next` continue `previous` (same sender, a later or the same step)? The same
    /// step must carry the same values bit for bit.
    pub fn check_continuity(&self, previous: &Packet, next: &Packet, period: f64) -> Result<(), Refusal> {
        if next.sender != previous.sender {
            return Err(Refusal::UnknownVehicle);
        }
        if next.step == previous.step {
            return if next == previous { Ok(()) } else { Err(Refusal::Discontinuous) };
        }
        if next.step < previous.step {
            return Err(Refusal::Discontinuous);
        }
        let dt = (next.step - previous.step) as f64 * period;
        // A little slack over the exact Taylor bound for rounding.
        let slack = 1e-9;
        for k in 0..5 {
            let a = if k < 3 { self.acceleration } else { self.angular_acceleration };
            // Angles wrap: the heading may cross ±π between packets.
            let moved = if k < 3 { next.eta[k] - previous.eta[k] } else { wrap_angle(next.eta[k] - previous.eta[k]) };
            let off_course = moved - dt * previous.eta_dot[k];
            let dvel = next.eta_dot[k] - previous.eta_dot[k];
            if off_course.abs() > a * dt * dt / 2.0 + slack || dvel.abs() > a * dt + slack {
                return Err(Refusal::Discontinuous);
            }
        }
        Ok(())
    }
}

/// The first packet of a vehicle must be its initial state: η exactly, and η̇ exactly
/// as [`crate::sim::Agent::step`] computes it from the initial ν.
pub fn check_initial(p: &Packet, initial: &crate::model::State) -> Result<(), Refusal> {
    let eta_dot = crate::model::kinematics(&initial.eta) * initial.nu;
    if p.step == 0 && (p.eta != initial.eta || p.eta_dot != eta_dot) {
        return Err(Refusal::NotInitialState);
    }
    Ok(())
}

/// Checks the deliveries a receiver got for step `n` against what the channel
/// prescribes: exactly one per link into `receiver` of `topology` from a sender not in
/// `absent` (vehicles the channel reports silent: their links are down), any order, each
/// carrying the sender's packet of step m(n) and that link's weight, with values that
/// pass [`PhysicalBounds::check_packet`]; none before m(n) exists. Without an
/// acceleration playout the delivered η̈ must be the packet's own.
pub fn check_deliveries(
    bounds: &PhysicalBounds,
    timing: &ChannelTiming,
    topology: &Topology,
    vehicles: usize,
    n: u64,
    receiver: usize,
    absent: &[usize],
    deliveries: &[Delivery],
) -> Result<(), Refusal> {
    check_deliveries_of(bounds, timing, topology, vehicles, n, receiver, absent, deliveries, false)
}

/// [`check_deliveries`], and with `lossy` (the modem channel, whose losses depend on
/// every vehicle's position) any subset of the topology's links may have delivered:
/// what a receiver can still check is that each delivery is one of its links, of the
/// delivered step, with the link's weight.
#[allow(clippy::too_many_arguments)]
pub fn check_deliveries_of(
    bounds: &PhysicalBounds,
    timing: &ChannelTiming,
    topology: &Topology,
    vehicles: usize,
    n: u64,
    receiver: usize,
    absent: &[usize],
    deliveries: &[Delivery],
    lossy: bool,
) -> Result<(), Refusal> {
    if receiver >= vehicles || absent.iter().any(|&v| v >= vehicles) {
        return Err(Refusal::UnknownVehicle);
    }
    if deliveries.len() > vehicles || absent.len() > vehicles {
        return Err(Refusal::WrongDeliveries);
    }
    for d in deliveries {
        if d.receiver != receiver {
            return Err(Refusal::UnknownVehicle);
        }
        bounds.check_packet(&d.packet, vehicles)?;
        if !(d.weight.is_finite() && finite(&d.acceleration)) {
            return Err(Refusal::NotFinite);
        }
        if d.acceleration.iter().take(3).any(|x| x.abs() > bounds.acceleration)
            || d.acceleration.iter().skip(3).any(|x| x.abs() > bounds.angular_acceleration)
        {
            return Err(Refusal::OutOfBounds);
        }
    }
    let expected_step = timing.delivered_step(n);
    let links: Vec<_> = match expected_step {
        Some(_) => topology.links_into(receiver).filter(|l| !absent.contains(&l.from)).collect(),
        None => Vec::new(),
    };
    if links.len() != deliveries.len() && !(lossy && deliveries.len() <= links.len()) {
        return Err(Refusal::WrongDeliveries);
    }
    if lossy && deliveries.iter().any(|d| !links.iter().any(|l| l.from == d.packet.sender)) {
        return Err(Refusal::WrongDeliveries);
    }
    for link in links {
        let mut matching = deliveries.iter().filter(|d| d.packet.sender == link.from);
        let d = match (matching.next(), matching.next()) {
            (Some(d), None) => d,
            (None, None) if lossy => continue,
            _ => return Err(Refusal::WrongDeliveries),
        };
        if Some(d.packet.step) != expected_step || d.weight != link.weight {
            return Err(Refusal::WrongDeliveries);
        }
        if timing.acceleration_playout.is_none() && d.acceleration != d.packet.eta_ddot {
            return Err(Refusal::WrongDeliveries);
        }
    }
    Ok(())
}

/// The channel's gate for packets that come from the vehicles: shape, bounds, the
/// initial state at step 0, continuity with the sender's last accepted packet.
/// [`PacketGate::admit`] only checks; [`PacketGate::accept`] records a packet the
/// protocol then took, so a refused or unused packet never becomes the reference.
#[derive(Clone, Debug)]
pub struct PacketGate {
    pub bounds: PhysicalBounds,
    period: f64,
    vehicles: usize,
    initial: Option<Vec<crate::model::State>>,
    last: Vec<Option<Packet>>,
    /// Senders that left the run and are expected back from their last accepted state.
    resuming: Vec<bool>,
}

impl PacketGate {
    /// A gate without initial states (step 0 is then only shape- and bound-checked).
    pub fn new(bounds: PhysicalBounds, period: f64, vehicles: usize) -> Self {
        Self { bounds, period, vehicles, initial: None, last: vec![None; vehicles], resuming: vec![false; vehicles] }
    }

    /// The gate of a scenario: its period, vehicles and initial states.
    pub fn for_scenario(s: &crate::scenario::Scenario) -> Self {
        let mut g = Self::new(PhysicalBounds::for_scenario(s), s.run.control_period, s.vehicles());
        g.initial = Some(crate::sim::initial_states(s));
        g
    }

    pub fn admit(&self, p: &Packet) -> Result<(), Refusal> {
        self.bounds.check_packet(p, self.vehicles)?;
        if let Some(initial) = &self.initial {
            check_initial(p, &initial[p.sender])?;
        }
        match &self.last[p.sender] {
            // Back from an absence: a restarted vehicle resumes from its last accepted
            // state, so its first packet back has exactly that pose (time went on, it
            // did not move); one that was only late continues it (Taylor bound).
            Some(prev) if self.resuming[p.sender] && p.step > prev.step => {
                if p.eta == prev.eta {
                    Ok(())
                } else {
                    self.bounds.check_continuity(prev, p, self.period)
                }
            }
            Some(prev) if p.step >= prev.step => self.bounds.check_continuity(prev, p, self.period),
            _ => Ok(()),
        }
    }

    pub fn accept(&mut self, p: &Packet) {
        if let Some(slot) = self.last.get_mut(p.sender) {
            *slot = Some(*p);
            self.resuming[p.sender] = false;
        }
    }

    /// A sender left the run: its next packet must resume from its last accepted one
    /// (same pose, any later step) instead of continuing it.
    pub fn expect_resume(&mut self, sender: usize) {
        if let Some(r) = self.resuming.get_mut(sender) {
            *r = true;
        }
    }
}

/// A receiver's gate for the delivery lists it gets: the topology in force (from the
/// scenario's own switching schedule, so a list cannot claim another), the exact list
/// that topology and the delay prescribe ([`check_deliveries`]), and continuity of each
/// sender's delivered packets.
#[derive(Clone, Debug)]
pub struct DeliveryGate {
    pub bounds: PhysicalBounds,
    receiver: usize,
    scenario: std::sync::Arc<crate::scenario::Scenario>,
    schedule: crate::topology::SwitchingSchedule,
    last: Vec<Option<Packet>>,
}

impl DeliveryGate {
    pub fn new(scenario: std::sync::Arc<crate::scenario::Scenario>, receiver: usize) -> Self {
        let schedule =
            crate::topology::SwitchingSchedule::sample(&scenario.rates, scenario.switching_ends, scenario.run.seed);
        let vehicles = scenario.vehicles();
        Self {
            bounds: PhysicalBounds::for_scenario(&scenario),
            receiver,
            scenario,
            schedule,
            last: vec![None; vehicles],
        }
    }

    /// Checks the list of step `n` that says topology `topology_number` (1..M a mode, 0
    /// the union, as [`crate::topology::ActiveTopology::number`]); on success records
    /// the delivered packets as the senders' references.
    /// `absent` are the vehicles the list reports silent: nothing from them is
    /// expected, and their packets are no reference any more (they may rejoin from
    /// another state).
    pub fn admit(
        &mut self,
        n: u64,
        topology_number: u64,
        absent: &[usize],
        deliveries: &[Delivery],
    ) -> Result<(), Refusal> {
        let s = &*self.scenario;
        let active = self.schedule.active_at(n as f64 * s.run.control_period);
        if active.number() as u64 != topology_number {
            return Err(Refusal::WrongDeliveries);
        }
        let topology = s.topology.get(active);
        // The modem channel's lists may lack any link (its losses depend on positions a
        // receiver does not have): only the links themselves are checked.
        let lossy = s.modem().is_some();
        check_deliveries_of(
            &self.bounds,
            &s.channel,
            topology,
            s.vehicles(),
            n,
            self.receiver,
            absent,
            deliveries,
            lossy,
        )?;
        for &v in absent {
            self.last[v] = None;
        }
        let period = s.run.control_period;
        for d in deliveries {
            if let Some(prev) = &self.last[d.packet.sender] {
                // Delivered steps m(n) rarely go back (a delay growing faster than 1 s/s);
                // then the older packet must lead up to the newer one.
                let (early, late) = if d.packet.step >= prev.step { (prev, &d.packet) } else { (&d.packet, prev) };
                self.bounds.check_continuity(early, late, period)?;
            }
        }
        for d in deliveries {
            let slot = &mut self.last[d.packet.sender];
            if slot.map_or(true, |p| d.packet.step >= p.step) {
                *slot = Some(d.packet);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channel::DelayModel;
    use crate::topology::Link;

    fn packet(sender: usize, step: u64, x: f64, vx: f64) -> Packet {
        Packet {
            sender,
            step,
            eta: Vector5::new(x, 0.0, 5.0, 0.0, 3.0),
            eta_dot: Vector5::new(vx, 0.0, 0.0, 0.0, 0.1),
            eta_ddot: Vector5::new(0.5, 0.0, 0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn packet_shape_and_bounds() {
        let b = PhysicalBounds::default();
        assert_eq!(b.check_packet(&packet(2, 0, 1.0, 1.0), 5), Ok(()));
        assert_eq!(b.check_packet(&packet(7, 0, 1.0, 1.0), 5), Err(Refusal::UnknownVehicle));
        assert_eq!(b.check_packet(&packet(1, 0, f64::NAN, 1.0), 5), Err(Refusal::NotFinite));
        assert_eq!(b.check_packet(&packet(1, 0, 1e300, 1.0), 5), Err(Refusal::OutOfBounds));
        assert_eq!(b.check_packet(&packet(1, 0, 1.0, 11.0), 5), Err(Refusal::OutOfBounds));
        let mut p = packet(1, 0, 1.0, 1.0);
        p.eta[3] = 1.6; // pitch beyond 90°
        assert_eq!(b.check_packet(&p, 5), Err(Refusal::OutOfBounds));
    }

    #[test]
    fn continuity_is_the_taylor_bound() {
        let b = PhysicalBounds { acceleration: 2.0, ..PhysicalBounds::default() };
        let t = 0.05;
        let p = packet(1, 10, 100.0, 1.0);
        // Three steps later (0.15 s) at constant speed 1 m/s: 0.15 m on.
        assert_eq!(b.check_continuity(&p, &packet(1, 13, 100.15, 1.0), t), Ok(()));
        // The bound at dt = 0.15 with a = 2: a dt²/2 = 0.0225 m; 0.02 passes, 0.03 does not.
        assert_eq!(b.check_continuity(&p, &packet(1, 13, 100.15 + 0.02, 1.0), t), Ok(()));
        assert_eq!(b.check_continuity(&p, &packet(1, 13, 100.15 + 0.03, 1.0), t), Err(Refusal::Discontinuous));
        // The forged "η + 5 m" of issue 10.
        assert_eq!(b.check_continuity(&p, &packet(1, 11, 105.05, 1.0), t), Err(Refusal::Discontinuous));
        // Speed jump beyond a·dt = 0.1 m/s in one step.
        assert_eq!(b.check_continuity(&p, &packet(1, 11, 100.05, 1.2), t), Err(Refusal::Discontinuous));
        // The same step again: only as an exact copy.
        assert_eq!(b.check_continuity(&p, &p, t), Ok(()));
        assert_eq!(b.check_continuity(&p, &packet(1, 10, 100.0 + 1e-12, 1.0), t), Err(Refusal::Discontinuous));
        assert_eq!(b.check_continuity(&p, &packet(1, 9, 100.0, 1.0), t), Err(Refusal::Discontinuous));
        // Heading wraps: −π + ε follows π − ε.
        let mut a = packet(1, 0, 0.0, 0.0);
        a.eta[4] = std::f64::consts::PI - 1e-4;
        a.eta_dot[4] = 0.004;
        let mut c = a;
        c.step = 1;
        c.eta[4] = -std::f64::consts::PI + 1e-4;
        assert_eq!(b.check_continuity(&a, &c, t), Ok(()));
    }

    fn timing() -> ChannelTiming {
        ChannelTiming { period: 0.05, delay: DelayModel::Constant { value: 0.1 }, acceleration_playout: None }
    }

    #[test]
    fn deliveries_must_be_what_the_topology_prescribes() {
        let b = PhysicalBounds::default();
        let topo = Topology {
            followers: 3,
            links: vec![Link { from: 0, to: 2, weight: 1.0 }, Link { from: 1, to: 2, weight: 0.5 }],
        };
        let d = |sender, step, weight| {
            let p = packet(sender, step, 1.0, 1.0);
            Delivery { receiver: 2, weight, packet: p, acceleration: p.eta_ddot }
        };
        let t = timing(); // lag 2 steps
        let check = |n, list: &[Delivery]| check_deliveries(&b, &t, &topo, 4, n, 2, &[], list);
        assert_eq!(check(10, &[d(0, 8, 1.0), d(1, 8, 0.5)]), Ok(()));
        assert_eq!(check(10, &[d(1, 8, 0.5), d(0, 8, 1.0)]), Ok(()), "any order");
        assert_eq!(check(1, &[]), Ok(()), "nothing before the first packet can have crossed");
        assert_eq!(check(10, &[]), Err(Refusal::WrongDeliveries), "the empty forged list of issue 10");
        assert_eq!(check(10, &[d(0, 8, 1.0)]), Err(Refusal::WrongDeliveries), "missing link");
        assert_eq!(check(10, &[d(0, 8, 1.0), d(0, 8, 1.0)]), Err(Refusal::WrongDeliveries), "repeated link");
        assert_eq!(check(10, &[d(0, 8, 1.0), d(3, 8, 0.5)]), Err(Refusal::WrongDeliveries), "not a link");
        assert_eq!(check(10, &[d(0, 8, 1.0), d(7, 8, 0.5)]), Err(Refusal::UnknownVehicle), "sender 7 of issue 10");
        assert_eq!(check(10, &[d(0, 8, 1.0), d(1, 8, 2.0)]), Err(Refusal::WrongDeliveries), "weight");
        assert_eq!(check(10, &[d(0, 7, 1.0), d(1, 8, 0.5)]), Err(Refusal::WrongDeliveries), "step");
        let mut nan = d(1, 8, 0.5);
        nan.packet.eta_dot[2] = f64::NAN;
        assert_eq!(check(10, &[d(0, 8, 1.0), nan]), Err(Refusal::NotFinite));
        let mut acc = d(1, 8, 0.5);
        acc.acceleration[0] = 0.25;
        assert_eq!(check(10, &[d(0, 8, 1.0), acc]), Err(Refusal::WrongDeliveries), "η̈ is the packet's own");
        let many: Vec<_> = (0..10).map(|_| d(0, 8, 1.0)).collect();
        assert_eq!(check(10, &many), Err(Refusal::WrongDeliveries), "longer than the formation");
        assert_eq!(check_deliveries(&b, &t, &topo, 4, 10, 9, &[], &[]), Err(Refusal::UnknownVehicle));
        // A sender reported absent has its links down: nothing from it is expected.
        assert_eq!(check_deliveries(&b, &t, &topo, 4, 10, 2, &[1], &[d(0, 8, 1.0)]), Ok(()));
        assert_eq!(
            check_deliveries(&b, &t, &topo, 4, 10, 2, &[1], &[d(0, 8, 1.0), d(1, 8, 0.5)]),
            Err(Refusal::WrongDeliveries)
        );
        assert_eq!(check_deliveries(&b, &t, &topo, 4, 10, 2, &[9], &[d(0, 8, 1.0)]), Err(Refusal::UnknownVehicle));
    }

    #[test]
    fn a_gate_takes_a_vehicle_back_only_from_where_it_left() {
        let mut g = PacketGate::new(PhysicalBounds::default(), 0.05, 3);
        let left = packet(1, 100, 50.0, 1.0);
        g.accept(&left);
        g.expect_resume(1);
        // Resumed 40 steps later at the same pose: taken.
        assert_eq!(g.admit(&Packet { step: 140, ..left }), Ok(()));
        // Kept going (only late): continues within the Taylor bound.
        let mut on = packet(1, 101, 50.05, 1.0);
        on.eta[4] += 0.05 * 0.1;
        assert_eq!(g.admit(&on), Ok(()));
        // Anywhere else (a stranger's resume): refused.
        assert_eq!(g.admit(&packet(1, 140, 1050.0, 1.0)), Err(Refusal::Discontinuous));
        g.accept(&Packet { step: 140, ..left });
        let mut next = packet(1, 141, 50.05, 1.0);
        next.eta[4] += 0.05 * 0.1;
        assert_eq!(g.admit(&next), Ok(()), "then it continues as usual");
        assert_eq!(g.admit(&Packet { step: 142, ..left }), Err(Refusal::Discontinuous), "and no longer resumes");
    }

    #[test]
    fn initial_packet_is_the_initial_state() {
        let st = crate::model::State {
            eta: Vector5::new(1.0, 2.0, 3.0, 0.0, 0.5),
            nu: Vector5::new(1.0, 0.0, 0.0, 0.0, 0.0),
        };
        let eta_dot = crate::model::kinematics(&st.eta) * st.nu;
        let mut p = Packet { sender: 1, step: 0, eta: st.eta, eta_dot, eta_ddot: Vector5::zeros() };
        assert_eq!(check_initial(&p, &st), Ok(()));
        p.eta[0] += 5.0;
        assert_eq!(check_initial(&p, &st), Err(Refusal::NotInitialState));
        p.step = 3;
        assert_eq!(check_initial(&p, &st), Ok(()), "only step 0 is pinned");
    }
}
