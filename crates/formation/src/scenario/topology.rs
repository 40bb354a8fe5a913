//! `[topology]`: the modes (listed links, or a generated graph and its split), the
//! transition rates Λ and the end of switching (docs/model.md "Generated topologies and
//! shapes"); the modem channel has no Markov chain, so no rates.

use super::checks::{invalid, non_negative};
use super::{limits, ScenarioError};
use crate::generate::{Graph, ModeSplit};
use crate::graph::{check_rates, uniform_rates, RatesError};
use crate::topology::{Link, Topology, TopologySet};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTopology {
    /// Each mode a list of links [from, to] or [from, to, weight], or a split of `graph`.
    modes: RawModes,
    /// A generated graph (then `modes` says how to split it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    graph: Option<RawGraph>,
    /// Uniform transition rate between any two modes (1/s), or
    rate: Option<f64>,
    /// the full transition-rate matrix Λ.
    rates: Option<Vec<Vec<f64>>>,
    /// Required by the paper's channel; the modem channel has no Markov chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    switching_ends: Option<f64>,
}

/// `topology.modes`: the modes' links listed (an array) or a split of `topology.graph`
/// (a table).
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum RawModes {
    Listed(Vec<Vec<Vec<f64>>>),
    Generated(RawModeSplit),
}

impl<'de> Deserialize<'de> for RawModes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
        struct ListOrTable;
        impl<'de> serde::de::Visitor<'de> for ListOrTable {
            type Value = RawModes;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of modes, each a list of [from, to] links, or a table such as { kind = \"round-robin\", count = 4 }")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<RawModes, A::Error> {
                Deserialize::deserialize(SeqAccessDeserializer::new(seq)).map(RawModes::Listed)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawModes, A::Error> {
                Deserialize::deserialize(MapAccessDeserializer::new(map)).map(RawModes::Generated)
            }
        }
        d.deserialize_any(ListOrTable)
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModeSplit {
    kind: ModeSplitKind,
    /// K of a round-robin split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    count: Option<i64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ModeSplitKind {
    RoundRobin,
    OnePerLink,
    AllInOne,
}

/// `topology.graph`; the keys a kind does not use must be absent (checked).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    kind: GraphKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    branching: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    seed: Option<i64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum GraphKind {
    Chain,
    Tree,
    BidirectionalPath,
    Ring,
    RandomTree,
}

/// The checked `[topology]`: the modes and their union, Λ and the end of switching.
#[derive(Debug)]
pub(super) struct CheckedTopology {
    pub(super) topology: TopologySet,
    pub(super) rates: DMatrix<f64>,
    pub(super) switching_ends: f64,
}

impl RawTopology {
    /// `[topology]` over followers 1..=n; `modem`: the channel is the modems' (no
    /// Markov chain: Λ = 0 and the union from t = 0).
    pub(super) fn check(&self, file: &str, n: usize, modem: bool) -> Result<CheckedTopology, ScenarioError> {
        let modes = self.modes(file, n)?;
        let topology =
            TopologySet::new(modes).map_err(|problem| ScenarioError::Topology { file: file.into(), problem })?;
        let m = topology.modes.len();
        if modem {
            self.no_switching_keys(file)?;
            return Ok(CheckedTopology { topology, rates: DMatrix::zeros(m, m), switching_ends: 0.0 });
        }
        let rates = self.rates(file, m)?;
        let switching_ends = self.switching_ends(file, &rates)?;
        Ok(CheckedTopology { topology, rates, switching_ends })
    }

    /// The modes' links: listed, or the generated graph split.
    fn modes(&self, file: &str, n: usize) -> Result<Vec<Topology>, ScenarioError> {
        let links_of_modes = match (&self.graph, &self.modes) {
            (None, RawModes::Listed(listed)) => {
                check_sizes(file, listed.len(), listed.iter().map(Vec::len).sum())?;
                let checked = |(k, mode): (usize, &Vec<Vec<f64>>)| {
                    let links = listed_links(file, k, mode)?;
                    check_mode(file, k, &links).map(|()| links)
                };
                listed.iter().enumerate().map(checked).collect::<Result<Vec<_>, _>>()?
            }
            (Some(graph), RawModes::Generated(split)) => {
                let links = generated_graph(file, graph)?.links(n);
                let generated = mode_split(file, split, links.len())?.modes(&links);
                check_sizes(file, generated.len(), links.len())?;
                for (k, links) in generated.iter().enumerate() {
                    check_mode(file, k, links)?;
                }
                generated
            }
            (Some(_), RawModes::Listed(_)) => return Err(invalid(
                file,
                "topology.modes",
                "lists links, but topology.graph generates them; split the graph with modes = { kind = \"round-robin\", count = K } (or \"one-per-link\", \"all-in-one\"), or remove topology.graph".into(),
            )),
            (None, RawModes::Generated(_)) => return Err(invalid(
                file,
                "topology.graph",
                "is missing: modes = { kind = … } splits a generated graph; add graph = { kind = \"chain\" } (or \"tree\", \"bidirectional-path\", \"ring\", \"random-tree\"), or list each mode's links".into(),
            )),
        };
        Ok(links_of_modes.into_iter().map(|links| Topology { followers: n, links }).collect())
    }

    /// With modems the MAC and the losses decide which links are up: no Markov keys.
    fn no_switching_keys(&self, file: &str) -> Result<(), ScenarioError> {
        let given = [
            self.rate.map(|_| "topology.rate"),
            self.rates.as_ref().map(|_| "topology.rates"),
            self.switching_ends.map(|_| "topology.switching_ends"),
        ];
        match given.into_iter().flatten().next() {
            Some(key) => Err(invalid(
                file,
                key,
                "is set, but with model = \"modem\" the MAC and the losses decide which links are up, over the union of the modes; remove it".into(),
            )),
            None => Ok(()),
        }
    }

    /// Λ of `m` modes: uniform (`rate`) or the matrix (`rates`), a generator.
    fn rates(&self, file: &str, m: usize) -> Result<DMatrix<f64>, ScenarioError> {
        let bad = |problem: String| invalid(file, "topology.rates", problem);
        match (&self.rate, &self.rates) {
            (Some(rate), None) => Ok(uniform_rates(m, non_negative(file, "topology.rate", *rate)?)),
            (None, Some(rows)) => {
                if rows.len() != m || rows.iter().any(|r| r.len() != m) {
                    return Err(bad(format!("must be a {m}×{m} matrix, one row and column per mode")));
                }
                let lam = DMatrix::from_fn(m, m, |i, j| rows[i][j]);
                check_rates(&lam).map_err(|e| match e {
                    RatesError::NotFinite { row, col, value } | RatesError::Negative { from: row, to: col, value } => {
                        bad(format!("[{row}][{col}] is {value}; off-diagonal rates must be finite and ≥ 0"))
                    }
                    RatesError::RowSum { row, sum } => bad(format!(
                        "row {row} sums to {sum}; each row of Λ must sum to 0 (diagonal = −sum of the others)"
                    )),
                    RatesError::NotSquare { .. } => {
                        bad(format!("must be a {m}×{m} matrix, one row and column per mode"))
                    }
                })?;
                Ok(lam)
            }
            _ => Err(invalid(file, "topology", "needs exactly one of `rate` (uniform) or `rates` (matrix Λ)".into())),
        }
    }

    /// The end of switching: given, ≥ 0, and not more switches before it than a
    /// schedule may hold.
    fn switching_ends(&self, file: &str, rates: &DMatrix<f64>) -> Result<f64, ScenarioError> {
        let key = "topology.switching_ends";
        let Some(ends) = self.switching_ends else {
            return Err(invalid(
                file,
                key,
                "is missing; give the time (s) from which the union graph is fixed (the run's duration or more: never)"
                    .into(),
            ));
        };
        let ends = non_negative(file, key, ends)?;
        let fastest_exit = (0..rates.nrows()).map(|i| -rates[(i, i)]).fold(0.0, f64::max);
        if fastest_exit * ends > limits::MAX_EXPECTED_SWITCHES {
            return Err(invalid(
                file,
                key,
                format!(
                    "is {ends} s and the fastest mode is left at {fastest_exit} /s (topology.rate or rates): about {:e} switches, more than the {:e} a switching schedule may hold; lower the rate or end switching earlier",
                    fastest_exit * ends,
                    limits::MAX_EXPECTED_SWITCHES
                ),
            ));
        }
        Ok(ends)
    }
}

/// At most `MAX_MODES` modes and `MAX_LINKS` links in all.
fn check_sizes(file: &str, modes: usize, total_links: usize) -> Result<(), ScenarioError> {
    if modes > limits::MAX_MODES {
        return Err(invalid(
            file,
            "topology.modes",
            format!("has {modes} modes, more than the {} allowed (Λ is modes × modes)", limits::MAX_MODES),
        ));
    }
    if total_links > limits::MAX_LINKS {
        return Err(invalid(
            file,
            "topology.modes",
            format!("has {total_links} links in all, more than the {} allowed", limits::MAX_LINKS),
        ));
    }
    Ok(())
}

/// Mode k's listed links: [from, to] or [from, to, weight] with whole vehicle ids.
fn listed_links(file: &str, k: usize, mode: &[Vec<f64>]) -> Result<Vec<Link>, ScenarioError> {
    let whole = |x: f64| x.is_finite() && x >= 0.0 && x.fract() == 0.0;
    mode.iter()
        .map(|link| match link.as_slice() {
            [from, to] | [from, to, _] if whole(*from) && whole(*to) => {
                let weight = link.get(2).copied().unwrap_or(1.0);
                Ok(Link { from: *from as usize, to: *to as usize, weight })
            }
            _ => Err(invalid(
                file,
                &format!("topology.modes[{k}]"),
                format!("has link {link:?}; write [from, to] or [from, to, weight] with vehicle ids"),
            )),
        })
        .collect()
}

/// No link twice in mode k, at most `MAX_IN_DEGREE` into one vehicle.
fn check_mode(file: &str, k: usize, links: &[Link]) -> Result<(), ScenarioError> {
    let key = format!("topology.modes[{k}]");
    let mut seen = std::collections::HashSet::new();
    let mut in_degree = std::collections::HashMap::<usize, usize>::new();
    for link in links {
        if !seen.insert((link.from, link.to)) {
            return Err(invalid(
                file,
                &key,
                format!(
                    "lists link [{}, {}] twice; give each link once (with the summed weight if that is meant)",
                    link.from, link.to
                ),
            ));
        }
        let degree = in_degree.entry(link.to).or_default();
        *degree += 1;
        if *degree > limits::MAX_IN_DEGREE {
            return Err(invalid(
                file,
                &key,
                format!(
                    "has more than {} links into vehicle {}; a vehicle hears at most {} others in one mode",
                    limits::MAX_IN_DEGREE,
                    link.to,
                    limits::MAX_IN_DEGREE
                ),
            ));
        }
    }
    Ok(())
}

/// `topology.graph` checked: each kind with exactly the keys it uses.
fn generated_graph(file: &str, g: &RawGraph) -> Result<Graph, ScenarioError> {
    let kind = match g.kind {
        GraphKind::Chain => "chain",
        GraphKind::Tree => "tree",
        GraphKind::BidirectionalPath => "bidirectional-path",
        GraphKind::Ring => "ring",
        GraphKind::RandomTree => "random-tree",
    };
    let unused =
        |key: &str, only: &str| invalid(file, key, format!("is only for kind = \"{only}\", not \"{kind}\"; remove it"));
    if g.kind != GraphKind::Tree && g.branching.is_some() {
        return Err(unused("topology.graph.branching", "tree"));
    }
    if g.kind != GraphKind::RandomTree && g.seed.is_some() {
        return Err(unused("topology.graph.seed", "random-tree"));
    }
    Ok(match g.kind {
        GraphKind::Chain => Graph::Chain,
        GraphKind::BidirectionalPath => Graph::BidirectionalPath,
        GraphKind::Ring => Graph::Ring,
        GraphKind::Tree => Graph::Tree { branching: tree_branching(file, g.branching)? },
        GraphKind::RandomTree => Graph::RandomTree { seed: random_tree_seed(file, g.seed)? },
    })
}

fn tree_branching(file: &str, branching: Option<i64>) -> Result<usize, ScenarioError> {
    let key = "topology.graph.branching";
    match branching {
        Some(b) if b >= 1 => Ok(usize::try_from(b).unwrap_or(usize::MAX)),
        Some(b) => Err(invalid(file, key, format!("is {b}; give the children per vehicle, a whole number ≥ 1"))),
        None => {
            Err(invalid(file, key, "is missing; kind = \"tree\" needs branching = b ≥ 1 (children per vehicle)".into()))
        }
    }
}

fn random_tree_seed(file: &str, seed: Option<i64>) -> Result<u64, ScenarioError> {
    let key = "topology.graph.seed";
    match seed {
        Some(seed) if seed >= 0 => Ok(seed as u64),
        Some(seed) => Err(invalid(
            file,
            key,
            format!("is {seed}; give a whole number 0..={} (the tree's own seed, not run.seed)", i64::MAX),
        )),
        None => Err(invalid(file, key, "is missing; kind = \"random-tree\" needs seed = s (0 or more)".into())),
    }
}

/// `topology.modes = { kind = … }` checked against the `links` the graph has.
fn mode_split(file: &str, m: &RawModeSplit, links: usize) -> Result<ModeSplit, ScenarioError> {
    match (m.kind, m.count) {
        (ModeSplitKind::RoundRobin, Some(k)) if k >= 1 && k as u64 <= links as u64 => {
            Ok(ModeSplit::RoundRobin { count: k as usize })
        }
        (ModeSplitKind::RoundRobin, Some(k)) => Err(invalid(
            file,
            "topology.modes.count",
            format!("is {k}, but the graph has {links} links; give 1..={links} so that every mode holds a link"),
        )),
        (ModeSplitKind::RoundRobin, None) => Err(invalid(
            file,
            "topology.modes.count",
            "is missing; kind = \"round-robin\" needs count = K, the number of modes".into(),
        )),
        (_, Some(_)) => Err(invalid(
            file,
            "topology.modes.count",
            "is only for kind = \"round-robin\"; remove it (\"one-per-link\" and \"all-in-one\" fix the count)".into(),
        )),
        (ModeSplitKind::OnePerLink, None) => Ok(ModeSplit::OnePerLink),
        (ModeSplitKind::AllInOne, None) => Ok(ModeSplit::AllInOne),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = "modes = [[[0, 1]], [[1, 2]], [[0, 4]], [[4, 3]]]\nrate = 0.5\nswitching_ends = 800.0\n";

    fn check(text: &str, modem: bool) -> Result<CheckedTopology, ScenarioError> {
        toml::from_str::<RawTopology>(text).unwrap().check("s.toml", 4, modem)
    }

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    #[test]
    fn the_papers_topology_by_hand() {
        let t = check(PAPER, false).unwrap();
        assert_eq!((t.topology.modes.len(), t.topology.union.links.len(), t.switching_ends), (4, 4, 800.0));
        // Leave each of 4 modes at 3 × 0.5 /s.
        assert_eq!(t.rates[(2, 2)], -1.5);
        assert_eq!(t.rates[(2, 0)], 0.5);
    }

    #[test]
    fn a_generated_chain_split_round_robin() {
        let t = check("graph = { kind = \"chain\" }\nmodes = { kind = \"round-robin\", count = 2 }\nrate = 1.0\nswitching_ends = 0.0\n", false)
            .unwrap();
        // 0→1→2→3→4: links 0 and 2 in mode 0, 1 and 3 in mode 1.
        let ends: Vec<Vec<(usize, usize)>> =
            t.topology.modes.iter().map(|m| m.links.iter().map(|l| (l.from, l.to)).collect()).collect();
        assert_eq!(ends, [vec![(0, 1), (2, 3)], vec![(1, 2), (3, 4)]]);
    }

    #[test]
    fn each_bad_value_names_its_key() {
        for (from, to, key) in [
            ("rate = 0.5", "rate = -0.5", "topology.rate"),
            ("rate = 0.5", "", "topology"),
            ("rate = 0.5", "rates = [[0.0]]", "topology.rates"),
            ("switching_ends = 800.0", "", "topology.switching_ends"),
            ("switching_ends = 800.0", "switching_ends = 1e9", "topology.switching_ends"),
            ("[[0, 1]], [[1, 2]]", "[[0, 1], [0, 1]], [[1, 2]]", "topology.modes[0]"),
            ("[[0, 1]], [[1, 2]]", "[[0, 1.5]], [[1, 2]]", "topology.modes[0]"),
        ] {
            assert_eq!(key_of(check(&PAPER.replace(from, to), false).unwrap_err()), key, "{to}");
        }
    }

    #[test]
    fn a_rates_matrix_is_checked_as_a_generator() {
        let with = |rates: &str| PAPER.replace("rate = 0.5", &format!("rates = {rates}"));
        let good = "[[-1.5, 0.5, 0.5, 0.5], [0.5, -1.5, 0.5, 0.5], [0.5, 0.5, -1.5, 0.5], [0.5, 0.5, 0.5, -1.5]]";
        assert_eq!(check(&with(good), false).unwrap().rates, uniform_rates(4, 0.5));
        let e = check(&with(&good.replace("[0.5, -1.5, 0.5, 0.5]", "[-0.5, -1.5, 1.5, 0.5]")), false).unwrap_err();
        assert_eq!(e.to_string(), "s.toml: `topology.rates` [1][0] is -0.5; off-diagonal rates must be finite and ≥ 0");
    }

    #[test]
    fn the_modem_channel_has_no_markov_keys() {
        let t = check("modes = [[[0, 1], [1, 2], [0, 4], [4, 3]]]\n", true).unwrap();
        assert_eq!((t.rates.shape(), t.switching_ends), ((1, 1), 0.0));
        assert_eq!(key_of(check(PAPER, true).unwrap_err()), "topology.rate");
    }

    #[test]
    fn generated_graphs_take_only_their_keys() {
        let g =
            |graph: &str, modes: &str| format!("graph = {graph}\nmodes = {modes}\nrate = 1.0\nswitching_ends = 1.0\n");
        let all = "{ kind = \"all-in-one\" }";
        for (text, key) in [
            (g("{ kind = \"chain\", branching = 2 }", all), "topology.graph.branching"),
            (g("{ kind = \"tree\" }", all), "topology.graph.branching"),
            (g("{ kind = \"tree\", branching = 0 }", all), "topology.graph.branching"),
            (g("{ kind = \"random-tree\", seed = -1 }", all), "topology.graph.seed"),
            (g("{ kind = \"ring\", seed = 1 }", all), "topology.graph.seed"),
            (g("{ kind = \"chain\" }", "{ kind = \"round-robin\", count = 5 }"), "topology.modes.count"),
            (g("{ kind = \"chain\" }", "{ kind = \"round-robin\" }"), "topology.modes.count"),
            (g("{ kind = \"chain\" }", "{ kind = \"one-per-link\", count = 2 }"), "topology.modes.count"),
            (g("{ kind = \"chain\" }", "[[[0, 1]]]"), "topology.modes"),
            ("modes = { kind = \"all-in-one\" }\nrate = 1.0\nswitching_ends = 1.0\n".into(), "topology.graph"),
        ] {
            assert_eq!(key_of(check(&text, false).unwrap_err()), key, "{text}");
        }
    }
}
