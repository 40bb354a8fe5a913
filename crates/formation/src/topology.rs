//! Communication graphs over the leader (vehicle 0) and followers 1..=N, their
//! Laplacians (the paper's L₁ and L₂), and Markov switching between them.

use crate::rng::{Rng, Stream};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A directed acoustic link: `to` hears `from` with weight a_ij (or c_i0 from the leader).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Link {
    pub from: usize,
    pub to: usize,
    pub weight: f64,
}

/// One communication graph (one Markov mode).
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    pub followers: usize,
    pub links: Vec<Link>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TopologyError {
    #[error("topology mode {mode}: link {from}→{to} names vehicle {bad}, but the formation has vehicles 0..={max}; fix the link or add the vehicle")]
    UnknownVehicle { mode: usize, from: usize, to: usize, bad: usize, max: usize },
    #[error("topology mode {mode}: link {from}→{to} points at the leader or at itself; links must end at a follower 1..={max} and join two different vehicles")]
    BadLink { mode: usize, from: usize, to: usize, max: usize },
    #[error("topology mode {mode}: link {from}→{to} has weight {weight}; weights must be finite and > 0")]
    BadWeight { mode: usize, from: usize, to: usize, weight: f64 },
    #[error("the union of the topology set has no spanning tree rooted at the leader: follower(s) {unreached:?} never hear vehicle 0, directly or through others; add a link that reaches them")]
    NoSpanningTree { unreached: Vec<usize> },
    #[error("the topology set is empty; give at least one mode")]
    Empty,
}

impl Topology {
    /// L₁: Laplacian of the follower graph, N × N, (L₁)ᵢᵢ = Σⱼ aᵢⱼ, (L₁)ᵢⱼ = −aᵢⱼ.
    pub fn follower_laplacian(&self) -> DMatrix<f64> {
        let mut l = DMatrix::zeros(self.followers, self.followers);
        for link in self.links.iter().filter(|l| l.from != 0) {
            let (i, j) = (link.to - 1, link.from - 1);
            l[(i, j)] -= link.weight;
            l[(i, i)] += link.weight;
        }
        l
    }

    /// L₂: diag(c_i0), the leader pinning gains.
    pub fn leader_pinning(&self) -> DMatrix<f64> {
        let mut l = DMatrix::zeros(self.followers, self.followers);
        for link in self.links.iter().filter(|l| l.from == 0) {
            l[(link.to - 1, link.to - 1)] += link.weight;
        }
        l
    }

    /// Links into `receiver`.
    pub fn links_into(&self, receiver: usize) -> impl Iterator<Item = &Link> {
        self.links.iter().filter(move |l| l.to == receiver)
    }

    /// Followers that hear the leader through a directed path ([`crate::graph::reached_from_leader`]).
    pub fn reached_from_leader(&self) -> Vec<bool> {
        crate::graph::reached_from_leader(self.followers, self.links.iter().map(|l| (l.from, l.to)))
    }

    /// Fewest links from the leader to each vehicle (index 0, the leader, is 0); `None`
    /// for a vehicle the leader does not reach. Breadth-first.
    pub fn hops_from_leader(&self) -> Vec<Option<usize>> {
        let mut hops = vec![None; self.followers + 1];
        hops[0] = Some(0);
        let mut frontier = std::collections::VecDeque::from([0usize]);
        while let Some(v) = frontier.pop_front() {
            let next = hops[v].map(|h| h + 1);
            for link in self.links.iter().filter(|l| l.from == v) {
                if hops[link.to].is_none() {
                    hops[link.to] = next;
                    frontier.push_back(link.to);
                }
            }
        }
        hops
    }

    fn validate(&self, mode: usize) -> Result<(), TopologyError> {
        let max = self.followers;
        for l in &self.links {
            for bad in [l.from, l.to] {
                if bad > max {
                    return Err(TopologyError::UnknownVehicle { mode, from: l.from, to: l.to, bad, max });
                }
            }
            if l.to == 0 || l.to == l.from {
                return Err(TopologyError::BadLink { mode, from: l.from, to: l.to, max });
            }
            if !(l.weight.is_finite() && l.weight > 0.0) {
                return Err(TopologyError::BadWeight { mode, from: l.from, to: l.to, weight: l.weight });
            }
        }
        Ok(())
    }
}

/// The set of Markov modes and their union G (the graph in force after switching ends).
#[derive(Clone, Debug, PartialEq)]
pub struct TopologySet {
    pub modes: Vec<Topology>,
    pub union: Topology,
}

impl TopologySet {
    /// Validates every mode and that the union has a spanning tree rooted at the leader.
    pub fn new(modes: Vec<Topology>) -> Result<Self, TopologyError> {
        let first = modes.first().ok_or(TopologyError::Empty)?;
        let followers = first.followers;
        for (k, m) in modes.iter().enumerate() {
            m.validate(k + 1)?;
        }
        let mut links: Vec<Link> = Vec::new();
        for link in modes.iter().flat_map(|m| &m.links) {
            // A link present in several modes keeps the largest weight it has in any.
            match links.iter_mut().find(|l| l.from == link.from && l.to == link.to) {
                Some(l) => l.weight = l.weight.max(link.weight),
                None => links.push(*link),
            }
        }
        let union = Topology { followers, links };
        let reached = union.reached_from_leader();
        let unreached: Vec<usize> = (1..=followers).filter(|&i| !reached[i]).collect();
        if !unreached.is_empty() {
            return Err(TopologyError::NoSpanningTree { unreached });
        }
        Ok(Self { modes, union })
    }

    pub fn get(&self, active: ActiveTopology) -> &Topology {
        match active {
            ActiveTopology::Mode(k) => &self.modes[k],
            ActiveTopology::Union => &self.union,
        }
    }
}

/// Which graph is in force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActiveTopology {
    /// Markov mode k (0-based index into [`TopologySet::modes`]).
    Mode(usize),
    /// The union G, fixed after the switching phase.
    Union,
}

impl ActiveTopology {
    /// 1-based mode number as the paper writes G₁..G_n; 0 for the union G.
    pub fn number(self) -> usize {
        match self {
            ActiveTopology::Mode(k) => k + 1,
            ActiveTopology::Union => 0,
        }
    }
}

/// A realisation of the continuous-time Markov chain over the modes, then the union.
#[derive(Clone, Debug, PartialEq)]
pub struct SwitchingSchedule {
    /// (time of entry, mode) in increasing time; first entry at t = 0.
    pub switches: Vec<(f64, usize)>,
    /// From this time on the union is in force.
    pub switching_ends: f64,
}

impl SwitchingSchedule {
    /// Samples the chain with transition rates Λ (Λᵢⱼ ≥ 0 for i ≠ j, rows sum to 0),
    /// starting in mode 0 (G₁), holding times Exp(−Λᵢᵢ), next mode j with probability
    /// Λᵢⱼ / (−Λᵢᵢ). Λ must have been validated (see `scenario`).
    pub fn sample(rates: &DMatrix<f64>, switching_ends: f64, seed: u64) -> Self {
        let mut rng = Rng::new(seed, Stream::Switching);
        let mut switches = vec![(0.0, 0usize)];
        let (mut t, mut mode) = (0.0, 0usize);
        loop {
            let exit = -rates[(mode, mode)];
            if exit <= 0.0 {
                break; // absorbing mode
            }
            t += rng.exponential(exit);
            if t >= switching_ends {
                break;
            }
            let mut pick = rng.uniform() * exit;
            let mut next = mode;
            for j in (0..rates.ncols()).filter(|&j| j != mode) {
                next = j;
                pick -= rates[(mode, j)];
                if pick < 0.0 {
                    break;
                }
            }
            mode = next;
            switches.push((t, mode));
        }
        Self { switches, switching_ends }
    }

    /// The graph in force at time t.
    pub fn active_at(&self, t: f64) -> ActiveTopology {
        if t >= self.switching_ends {
            return ActiveTopology::Union;
        }
        let idx = self.switches.partition_point(|&(ts, _)| ts <= t);
        ActiveTopology::Mode(self.switches[idx.saturating_sub(1)].1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::uniform_rates;

    fn graph(links: &[(usize, usize)]) -> Topology {
        Topology { followers: 4, links: links.iter().map(|&(from, to)| Link { from, to, weight: 1.0 }).collect() }
    }

    #[test]
    fn laplacians_by_hand() {
        let g = graph(&[(0, 1), (1, 2), (0, 4), (4, 3)]);
        #[rustfmt::skip]
        let l1 = DMatrix::from_row_slice(4, 4, &[
             0.0,  0.0, 0.0,  0.0,
            -1.0,  1.0, 0.0,  0.0,
             0.0,  0.0, 1.0, -1.0,
             0.0,  0.0, 0.0,  0.0,
        ]);
        assert_eq!(g.follower_laplacian(), l1);
        assert_eq!(g.leader_pinning(), DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.0, 0.0, 1.0])));
        // Row sums of L₁ vanish (it is a Laplacian).
        for i in 0..4 {
            assert_eq!(g.follower_laplacian().row(i).sum(), 0.0);
        }
    }

    #[test]
    fn union_of_tdma_set_has_spanning_tree_but_modes_do_not() {
        let modes = vec![graph(&[(0, 1)]), graph(&[(1, 2)]), graph(&[(0, 4)]), graph(&[(4, 3)])];
        let set = TopologySet::new(modes).unwrap();
        assert_eq!(set.union.links.len(), 4);
        assert!(set.union.reached_from_leader().iter().all(|&r| r));
        assert!(!set.modes[0].reached_from_leader()[2]);
    }

    #[test]
    fn hops_count_the_shortest_path_from_the_leader() {
        // 0→1→2→3 and the shortcut 0→3; 4 unreached.
        let g = graph(&[(0, 1), (1, 2), (2, 3), (0, 3)]);
        assert_eq!(g.hops_from_leader(), [Some(0), Some(1), Some(2), Some(1), None]);
    }

    #[test]
    fn union_without_spanning_tree_is_named() {
        let err = TopologySet::new(vec![graph(&[(0, 1)]), graph(&[(1, 2), (3, 4)])]).unwrap_err();
        assert_eq!(err, TopologyError::NoSpanningTree { unreached: vec![3, 4] });
        assert!(err.to_string().contains("no spanning tree rooted at the leader"));
    }

    #[test]
    fn links_to_missing_vehicles_are_rejected() {
        let err = TopologySet::new(vec![graph(&[(0, 7)])]).unwrap_err();
        assert!(matches!(err, TopologyError::UnknownVehicle { bad: 7, .. }));
        assert!(matches!(TopologySet::new(vec![graph(&[(1, 0)])]).unwrap_err(), TopologyError::BadLink { .. }));
    }

    #[test]
    fn markov_chain_occupancy_and_rate_match_theory() {
        // Uniform rates 0.5 s⁻¹ between 4 modes: exit rate 1.5 s⁻¹, stationary law uniform.
        let rates = uniform_rates(4, 0.5);
        let horizon = 40_000.0;
        let s = SwitchingSchedule::sample(&rates, horizon, 11);
        let switches = (s.switches.len() - 1) as f64;
        assert!((switches / horizon - 1.5).abs() < 0.03, "rate {}", switches / horizon);
        let mut occupancy = [0.0; 4];
        for w in s.switches.windows(2) {
            occupancy[w[0].1] += w[1].0 - w[0].0;
        }
        for o in occupancy {
            assert!((o / horizon - 0.25).abs() < 0.01, "{o}");
        }
        assert!(s.switches.windows(2).all(|w| w[0].1 != w[1].1), "a jump changes the mode");
    }

    #[test]
    fn union_after_switching_ends() {
        let s = SwitchingSchedule::sample(&uniform_rates(4, 0.5), 800.0, 3);
        assert_eq!(s.active_at(800.0), ActiveTopology::Union);
        assert_eq!(s.active_at(0.0), ActiveTopology::Mode(0));
        let (t1, m1) = s.switches[1];
        assert_eq!(s.active_at(t1), ActiveTopology::Mode(m1));
    }
}
