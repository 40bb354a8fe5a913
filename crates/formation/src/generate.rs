//! Scenarios of any size: communication graphs over the leader 0 and followers 1..=N,
//! their split into Markov modes, and formation shapes for the followers' offsets
//! (docs/model.md, "Generated topologies and shapes"). The functions take values the
//! scenario parser has validated; they are exact and deterministic (the random tree
//! draws from its own seeded stream).

use crate::topology::Link;
use crate::Vector5;
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

/// A communication graph over the leader and `followers` followers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Graph {
    /// 0→1→2→…→N.
    Chain,
    /// Breadth-first tree rooted at the leader: follower i hears (i − 1) / b (integer
    /// division), so the leader has b children, follower 1 the next b, and so on.
    Tree { branching: usize },
    /// 0→1, and i→i+1, i+1→i for i = 1..N−1.
    BidirectionalPath,
    /// 0→1, i→i+1 for i = 1..N−1, and N→1 (closes the followers' ring; none for N = 1).
    Ring,
    /// Follower i hears a parent drawn uniformly from {0, …, i − 1}, for i = 1..=N.
    RandomTree { seed: u64 },
}

/// The ChaCha stream of the random tree. The scenario's streams are 1 (initial states)
/// and 2 (switching) of the run seed (`rng.rs`); the tree has its own seed and this
/// stream, so that it never shares draws with either, even when both seeds are equal.
const RANDOM_TREE_STREAM: u64 = 3;

impl Graph {
    /// The links, every weight 1, in the order of the docs (the order round-robin deals
    /// them): by receiver for the trees, chain and ring (N→1 last), and for the
    /// bidirectional path 0→1, then 1→2, 2→1, 2→3, 3→2, ….
    pub fn links(self, followers: usize) -> Vec<Link> {
        let link = |from, to| Link { from, to, weight: 1.0 };
        let n = followers;
        match self {
            Graph::Chain => (1..=n).map(|i| link(i - 1, i)).collect(),
            Graph::Tree { branching } => (1..=n).map(|i| link((i - 1) / branching, i)).collect(),
            Graph::BidirectionalPath => {
                let mut links = vec![link(0, 1)];
                for i in 1..n {
                    links.extend([link(i, i + 1), link(i + 1, i)]);
                }
                links
            }
            Graph::Ring => {
                let mut links: Vec<Link> = (1..=n).map(|i| link(i - 1, i)).collect();
                if n >= 2 {
                    links.push(link(n, 1));
                }
                links
            }
            Graph::RandomTree { seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(RANDOM_TREE_STREAM);
                (1..=n)
                    .map(|i| {
                        // 53 random bits as in `rng.rs`; floor(u · i) < i since u < 1.
                        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                        link((u * i as f64) as usize, i)
                    })
                    .collect()
            }
        }
    }
}

/// How a graph's links are split into Markov modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeSplit {
    /// TDMA-like: link l (in [`Graph::links`] order, from 0) goes to mode l mod count.
    RoundRobin { count: usize },
    /// Mode l holds link l alone.
    OnePerLink,
    /// One mode with every link (no switching).
    AllInOne,
}

impl ModeSplit {
    /// Number of modes for `links` links.
    pub fn count(self, links: usize) -> usize {
        match self {
            ModeSplit::RoundRobin { count } => count,
            ModeSplit::OnePerLink => links,
            ModeSplit::AllInOne => 1,
        }
    }

    /// The modes, each a list of links in their order. A round-robin count must be
    /// 1..=links.len() (the parser checks it), so that no mode is empty.
    pub fn modes(self, links: &[Link]) -> Vec<Vec<Link>> {
        let k = self.count(links.len());
        let mut modes = vec![Vec::new(); k];
        for (l, link) in links.iter().enumerate() {
            modes[l % k].push(*link);
        }
        modes
    }
}

/// Formation shapes: desired (north, east, down) offsets from the leader, fixed in the
/// world frame, every follower at depth offset 0. Follower i = 1..=N, s the spacing (m).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// Behind the leader: follower i at (−i·s, 0).
    Column,
    /// The paper's layout: alternately behind and ahead, follower i at (∓⌈i/2⌉·s, 0),
    /// odd i behind (paper: −10, 10, −20, 20 m).
    CentredColumn,
    /// Beside the leader: follower i at (0, ±⌈i/2⌉·s), odd i east, even i west.
    LineAbreast,
    /// A V opening backwards: pair k = ⌈i/2⌉ at (−k·s, ±k·s), odd i east.
    Wedge,
    /// Rows of c = ⌈√N⌉ behind the leader, centred on its track: follower i (j = i − 1)
    /// in row r = ⌊j / c⌋ and column q = j mod c at (−(r + 1)·s, (q − (c − 1)/2)·s).
    Grid,
}

impl Shape {
    /// Offsets by vehicle id, index 0 (the leader) zero; angle offsets zero.
    pub fn offsets(self, followers: usize, spacing: f64) -> Vec<Vector5> {
        let columns = (1..=followers).find(|c| c * c >= followers).unwrap_or(1);
        let slot = |i: usize| -> (f64, f64) {
            let pair = i.div_ceil(2) as f64;
            let side = if i % 2 == 1 { 1.0 } else { -1.0 };
            match self {
                Shape::Column => (-(i as f64), 0.0),
                Shape::CentredColumn => (-side * pair, 0.0),
                Shape::LineAbreast => (0.0, side * pair),
                Shape::Wedge => (-pair, side * pair),
                Shape::Grid => {
                    let (row, column) = ((i - 1) / columns, (i - 1) % columns);
                    (-(row as f64 + 1.0), column as f64 - (columns as f64 - 1.0) / 2.0)
                }
            }
        };
        std::iter::once(Vector5::zeros())
            .chain((1..=followers).map(|i| {
                let (north, east) = slot(i);
                Vector5::new(north * spacing, east * spacing, 0.0, 0.0, 0.0)
            }))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs(links: &[Link]) -> Vec<(usize, usize)> {
        assert!(links.iter().all(|l| l.weight == 1.0));
        links.iter().map(|l| (l.from, l.to)).collect()
    }

    #[test]
    fn chain_of_three() {
        assert_eq!(pairs(&Graph::Chain.links(3)), [(0, 1), (1, 2), (2, 3)]);
    }

    #[test]
    fn binary_tree_of_six() {
        // 0 → 1, 2; 1 → 3, 4; 2 → 5, 6.
        assert_eq!(pairs(&Graph::Tree { branching: 2 }.links(6)), [(0, 1), (0, 2), (1, 3), (1, 4), (2, 5), (2, 6)]);
        // Branching 1 is the chain; branching ≥ N a star on the leader.
        assert_eq!(Graph::Tree { branching: 1 }.links(5), Graph::Chain.links(5));
        assert_eq!(pairs(&Graph::Tree { branching: 3 }.links(3)), [(0, 1), (0, 2), (0, 3)]);
    }

    #[test]
    fn ring_of_four() {
        assert_eq!(pairs(&Graph::Ring.links(4)), [(0, 1), (1, 2), (2, 3), (3, 4), (4, 1)]);
        assert_eq!(pairs(&Graph::Ring.links(1)), [(0, 1)], "no self-loop 1→1");
    }

    #[test]
    fn bidirectional_path_of_three() {
        assert_eq!(pairs(&Graph::BidirectionalPath.links(3)), [(0, 1), (1, 2), (2, 1), (2, 3), (3, 2)]);
        assert_eq!(pairs(&Graph::BidirectionalPath.links(1)), [(0, 1)]);
    }

    #[test]
    fn random_tree_is_a_reproducible_spanning_tree() {
        let n = 40;
        let mut trees = std::collections::HashSet::new();
        for seed in 0..50 {
            let links = Graph::RandomTree { seed }.links(n);
            assert_eq!(links, Graph::RandomTree { seed }.links(n), "seed {seed} reproducible");
            // Follower i hears exactly one earlier vehicle: a tree rooted at the leader.
            assert_eq!(links.len(), n);
            for (k, l) in links.iter().enumerate() {
                assert_eq!(l.to, k + 1);
                assert!(l.from < l.to, "seed {seed}: parent {} of {} not earlier", l.from, l.to);
            }
            let set = crate::topology::TopologySet::new(vec![crate::topology::Topology { followers: n, links }])
                .expect("spanning tree");
            assert!(set.union.reached_from_leader().iter().all(|&r| r));
            trees.insert(pairs(&set.union.links));
        }
        assert_eq!(trees.len(), 50, "different seeds give different trees");
        // Not the deterministic shapes: some follower past the leader's children has a
        // parent other than its predecessor.
        let links = Graph::RandomTree { seed: 7 }.links(n);
        assert!(links.iter().any(|l| l.from + 1 != l.to) && links.iter().any(|l| l.from != 0));
    }

    #[test]
    fn random_tree_parents_are_uniform() {
        // Follower 4 draws its parent from {0, 1, 2, 3}: each with probability 1/4.
        let draws = 4000;
        let mut counts = [0usize; 4];
        for seed in 0..draws {
            counts[Graph::RandomTree { seed }.links(4)[3].from] += 1;
        }
        // 1000 expected each, standard deviation √(4000 · 1/4 · 3/4) ≈ 27.
        for c in counts {
            assert!((c as i64 - 1000).abs() < 150, "{counts:?}");
        }
    }

    #[test]
    fn round_robin_deals_links_in_order() {
        let links = Graph::Chain.links(6);
        let modes = ModeSplit::RoundRobin { count: 4 }.modes(&links);
        let got: Vec<_> = modes.iter().map(|m| pairs(m)).collect();
        assert_eq!(got, vec![vec![(0, 1), (4, 5)], vec![(1, 2), (5, 6)], vec![(2, 3)], vec![(3, 4)]]);
        let path = Graph::BidirectionalPath.links(3);
        let got: Vec<_> = ModeSplit::RoundRobin { count: 2 }.modes(&path).iter().map(|m| pairs(m)).collect();
        assert_eq!(got, vec![vec![(0, 1), (2, 1), (3, 2)], vec![(1, 2), (2, 3)]]);
    }

    #[test]
    fn one_per_link_and_all_in_one() {
        let links = Graph::Ring.links(3);
        let one: Vec<_> = ModeSplit::OnePerLink.modes(&links).iter().map(|m| pairs(m)).collect();
        assert_eq!(one, vec![vec![(0, 1)], vec![(1, 2)], vec![(2, 3)], vec![(3, 1)]]);
        let all: Vec<_> = ModeSplit::AllInOne.modes(&links).iter().map(|m| pairs(m)).collect();
        assert_eq!(all, vec![vec![(0, 1), (1, 2), (2, 3), (3, 1)]]);
    }

    fn north_east(shape: Shape, n: usize, spacing: f64) -> Vec<(f64, f64)> {
        let offsets = shape.offsets(n, spacing);
        assert_eq!(offsets.len(), n + 1);
        assert_eq!(offsets[0], Vector5::zeros());
        assert!(offsets.iter().all(|d| d[2] == 0.0 && d[3] == 0.0 && d[4] == 0.0));
        offsets[1..].iter().map(|d| (d[0], d[1])).collect()
    }

    #[test]
    fn shapes_by_hand() {
        assert_eq!(north_east(Shape::Column, 3, 10.0), [(-10.0, 0.0), (-20.0, 0.0), (-30.0, 0.0)]);
        assert_eq!(north_east(Shape::CentredColumn, 4, 10.0), [(-10.0, 0.0), (10.0, 0.0), (-20.0, 0.0), (20.0, 0.0)]);
        assert_eq!(north_east(Shape::LineAbreast, 3, 5.0), [(0.0, 5.0), (0.0, -5.0), (0.0, 10.0)]);
        assert_eq!(north_east(Shape::Wedge, 4, 10.0), [(-10.0, 10.0), (-10.0, -10.0), (-20.0, 20.0), (-20.0, -20.0)]);
        // 5 followers: rows of ⌈√5⌉ = 3 centred on the track, the second row part-filled.
        assert_eq!(
            north_east(Shape::Grid, 5, 10.0),
            [(-10.0, -10.0), (-10.0, 0.0), (-10.0, 10.0), (-20.0, -10.0), (-20.0, 0.0)]
        );
        // 4 followers: 2 × 2, half a spacing either side of the track.
        assert_eq!(north_east(Shape::Grid, 4, 2.0), [(-2.0, -1.0), (-2.0, 1.0), (-4.0, -1.0), (-4.0, 1.0)]);
        assert_eq!(north_east(Shape::Grid, 1, 3.0), [(-3.0, 0.0)]);
    }

    #[test]
    fn grid_slots_are_distinct_and_square() {
        for n in [1, 2, 8, 16, 63, 64, 65] {
            let slots = north_east(Shape::Grid, n, 10.0);
            let columns = (n as f64).sqrt().ceil();
            for (a, p) in slots.iter().enumerate() {
                assert!(slots[..a].iter().all(|q| q != p), "n = {n}: slot {p:?} twice");
                assert!(p.1.abs() <= (columns - 1.0) / 2.0 * 10.0);
            }
            assert!(slots.iter().map(|p| -p.0 / 10.0).fold(0.0, f64::max) <= columns);
        }
    }
}
