//! Generated scenarios ([formation], topology.graph, modes = { kind }): what they parse
//! to, that the explicit forms are unchanged, and one `error:` line naming the key for
//! every bad generator input.

use crate::common::*;
use formation::scenario::Scenario;
use formation::topology::Link;

fn shipped_text(name: &str) -> String {
    std::fs::read_to_string(repo().join(format!("scenarios/{name}.toml"))).unwrap()
}

fn shipped(name: &str) -> Scenario {
    formation::files::load_scenario(&repo().join(format!("scenarios/{name}.toml")))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// `text` with each `from` replaced once by its `to` (each must be there).
fn edited(text: &str, edits: &[(&str, &str)]) -> String {
    edits.iter().fold(text.to_string(), |t, (from, to)| {
        assert!(t.contains(from), "test setup: `{from}` not in the text");
        t.replacen(from, to, 1)
    })
}

fn error_of(name: &str, text: &str) -> String {
    let e = load_text(&temp_dir(name), text).expect_err("must be rejected");
    assert!(!e.contains('\n'), "one line: {e}");
    e
}

/// The tree-16 scenario with `edits`, and its error line.
fn tree16_error(name: &str, edits: &[(&str, &str)]) -> String {
    error_of(name, &edited(&shipped_text("tree-16"), edits))
}

fn pairs(links: &[Link]) -> Vec<(usize, usize)> {
    links.iter().map(|l| (l.from, l.to)).collect()
}

fn mode_pairs(s: &Scenario) -> Vec<Vec<(usize, usize)>> {
    s.topology.modes.iter().map(|m| pairs(&m.links)).collect()
}

const PAPER_FOLLOWERS: &str = "[[followers]]
id = 1
offset = [-10.0, 0.0, 0.0]   # desired (north, east, down) displacement from the leader, m
[[followers]]
id = 2
offset = [10.0, 0.0, 0.0]
[[followers]]
id = 3
offset = [-20.0, 0.0, 0.0]
[[followers]]
id = 4
offset = [20.0, 0.0, 0.0]
";

const PAPER_MODES: &str = "modes = [
  [[0, 1]],   # G1
  [[1, 2]],   # G2
  [[0, 4]],   # G3
  [[4, 3]],   # G4
]";

#[test]
fn explicit_paper_files_parse_as_before() {
    let paper = paper();
    assert_eq!(mode_pairs(&paper), vec![vec![(0, 1)], vec![(1, 2)], vec![(0, 4)], vec![(4, 3)]]);
    let north: Vec<f64> = paper.offsets.iter().map(|d| d[0]).collect();
    assert_eq!(north, [0.0, -10.0, 10.0, -20.0, 20.0]);
    assert!(paper.offsets.iter().all(|d| d[1] == 0.0 && d[2] == 0.0));
    let ring = shipped("paper-ring");
    assert_eq!(
        mode_pairs(&ring),
        vec![vec![(0, 1), (1, 2)], vec![(2, 3), (3, 4)], vec![(0, 4), (4, 3)], vec![(3, 2), (2, 1)]]
    );
    assert_eq!(ring.offsets, paper.offsets);
    assert_eq!(shipped("paper-playout").topology, paper.topology);
}

#[test]
fn the_centred_column_is_the_papers_formation_exactly() {
    let text = edited(
        &paper_text(),
        &[(PAPER_FOLLOWERS, "[formation]\nshape = \"centred-column\"\nspacing = 10.0\nfollowers = 4\n")],
    );
    assert_eq!(load_text(&temp_dir("centred"), &text).unwrap(), paper());
}

#[test]
fn a_generated_graph_serves_listed_followers() {
    // The paper's four followers on a chain dealt round-robin to 4 modes: one link each,
    // link l (into follower l + 1) in mode l.
    let text = edited(
        &paper_text(),
        &[(PAPER_MODES, "graph = { kind = \"chain\" }\nmodes = { kind = \"round-robin\", count = 4 }")],
    );
    let s = load_text(&temp_dir("chain4"), &text).unwrap();
    assert_eq!(mode_pairs(&s), vec![vec![(0, 1)], vec![(1, 2)], vec![(2, 3)], vec![(3, 4)]]);
    assert_eq!(s.offsets, paper().offsets);
    assert_eq!(s.rates, paper().rates);
    // All in one: a single mode, Λ = [0].
    let text =
        edited(&paper_text(), &[(PAPER_MODES, "graph = { kind = \"ring\" }\nmodes = { kind = \"all-in-one\" }")]);
    let s = load_text(&temp_dir("ring-all"), &text).unwrap();
    assert_eq!(mode_pairs(&s), vec![vec![(0, 1), (1, 2), (2, 3), (3, 4), (4, 1)]]);
    assert_eq!(s.rates.shape(), (1, 1));
    assert_eq!(s.rates[(0, 0)], 0.0);
}

#[test]
fn shipped_generated_scenarios_hold_what_their_comments_say() {
    let tree16 = shipped("tree-16");
    assert_eq!(tree16.followers(), 16);
    // Binary tree: follower i hears (i − 1) / 2; link l (into l + 1) in mode l mod 4.
    let expected: Vec<Vec<(usize, usize)>> =
        (0..4).map(|k| (1..=16).filter(|i| (i - 1) % 4 == k).map(|i| ((i - 1) / 2, i)).collect()).collect();
    assert_eq!(mode_pairs(&tree16), expected);
    assert_eq!(tree16.topology.union.hops_from_leader().into_iter().max().flatten(), Some(4));
    // 4 × 4 grid at 10 m: follower 1 in the first row, leftmost; 16 in the last, rightmost.
    assert_eq!((tree16.offsets[1][0], tree16.offsets[1][1]), (-10.0, -15.0));
    assert_eq!((tree16.offsets[16][0], tree16.offsets[16][1]), (-40.0, 15.0));

    let tree64 = shipped("tree-64");
    assert_eq!(tree64.followers(), 64);
    assert_eq!(tree64.topology.modes.len(), 4);
    assert!(tree64.topology.modes.iter().all(|m| m.links.len() == 16));
    assert_eq!(tree64.topology.union.hops_from_leader().into_iter().max().flatten(), Some(3));
    assert_eq!((tree64.offsets[64][0], tree64.offsets[64][1]), (-80.0, 35.0));

    let random8 = shipped("random-tree-8");
    assert_eq!(random8.followers(), 8);
    // A random tree: each follower hears exactly one vehicle with a smaller id.
    let union = &random8.topology.union;
    let mut receivers: Vec<usize> = union.links.iter().map(|l| l.to).collect();
    receivers.sort();
    assert_eq!(receivers, (1..=8).collect::<Vec<_>>());
    assert!(union.links.iter().all(|l| l.from < l.to), "{:?}", union.links);
    assert_eq!(union.hops_from_leader().into_iter().max().flatten(), Some(3));
    // Wedge: pair k at (−10k, ±10k), odd followers east.
    assert_eq!((random8.offsets[7][0], random8.offsets[7][1]), (-40.0, 40.0));
    assert_eq!((random8.offsets[8][0], random8.offsets[8][1]), (-40.0, -40.0));
}

#[test]
fn check_prints_the_generated_modes_and_slots() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_formation-sim"))
        .args(["check", repo().join("scenarios/tree-16.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    for line in [
        "  G1: 0→1 2→5 4→9 6→13",
        "  G4: 1→4 3→8 5→12 7→16",
        "  union G (from 800 s): 16 links",
        "  1: (-10, -15, 0) m, 1 hop",
        "  16: (-40, 15, 0) m, 4 hops",
    ] {
        assert!(stdout.lines().any(|l| l == line), "missing `{line}` in:\n{stdout}");
    }
}

#[test]
fn follower_count_out_of_range_is_named() {
    for (count, name) in [("0", "n0"), ("-3", "nneg"), ("1025", "nbig")] {
        let e = tree16_error(name, &[("followers = 16", &format!("followers = {count}"))]);
        assert!(e.contains(&format!("`formation.followers` is {count}")) && e.contains("1..=1024"), "{e}");
    }
}

#[test]
fn spacing_must_be_finite_and_positive() {
    for (spacing, name) in [("0.0", "s0"), ("-10.0", "sneg"), ("nan", "snan"), ("inf", "sinf")] {
        let e = tree16_error(name, &[("spacing = 10.0", &format!("spacing = {spacing}"))]);
        assert!(e.contains("`formation.spacing` is") && e.contains("finite and > 0"), "{e}");
    }
    // Finite, but the fourth row would be at −4e308 m.
    let e = tree16_error("shuge", &[("spacing = 10.0", "spacing = 1e308")]);
    assert!(e.contains("`formation.spacing` is 1e308") && e.contains("not be a finite offset"), "{e}");
}

#[test]
fn tree_branching_is_checked() {
    let e = tree16_error("b0", &[("branching = 2", "branching = 0")]);
    assert!(e.contains("`topology.graph.branching` is 0") && e.contains("≥ 1"), "{e}");
    let e = tree16_error("bmissing", &[("kind = \"tree\", branching = 2", "kind = \"tree\"")]);
    assert!(e.contains("`topology.graph.branching` is missing"), "{e}");
    let e = tree16_error("bchain", &[("kind = \"tree\", branching = 2", "kind = \"chain\", branching = 2")]);
    assert!(e.contains("`topology.graph.branching` is only for kind = \"tree\", not \"chain\""), "{e}");
}

#[test]
fn random_tree_seed_is_checked() {
    let graph = "graph = { kind = \"tree\", branching = 2 }";
    let e = tree16_error("seedneg", &[(graph, "graph = { kind = \"random-tree\", seed = -1 }")]);
    assert!(e.contains("`topology.graph.seed` is -1") && e.contains("0..=9223372036854775807"), "{e}");
    let e = tree16_error("seedmissing", &[(graph, "graph = { kind = \"random-tree\" }")]);
    assert!(e.contains("`topology.graph.seed` is missing"), "{e}");
    let e = tree16_error("seedring", &[(graph, "graph = { kind = \"ring\", seed = 3 }")]);
    assert!(e.contains("`topology.graph.seed` is only for kind = \"random-tree\""), "{e}");
    // The largest seed TOML holds is in range.
    let text =
        edited(&shipped_text("tree-16"), &[(graph, "graph = { kind = \"random-tree\", seed = 9223372036854775807 }")]);
    load_text(&temp_dir("seedmax"), &text).unwrap();
}

#[test]
fn mode_count_must_leave_no_mode_empty() {
    let split = "modes = { kind = \"round-robin\", count = 4 }";
    let e = tree16_error("k0", &[(split, "modes = { kind = \"round-robin\", count = 0 }")]);
    assert!(e.contains("`topology.modes.count` is 0, but the graph has 16 links; give 1..=16"), "{e}");
    let e = tree16_error("k17", &[(split, "modes = { kind = \"round-robin\", count = 17 }")]);
    assert!(e.contains("`topology.modes.count` is 17, but the graph has 16 links"), "{e}");
    let e = tree16_error("kmissing", &[(split, "modes = { kind = \"round-robin\" }")]);
    assert!(e.contains("`topology.modes.count` is missing"), "{e}");
    let e = tree16_error("kall", &[(split, "modes = { kind = \"all-in-one\", count = 2 }")]);
    assert!(e.contains("`topology.modes.count` is only for kind = \"round-robin\""), "{e}");
    // K = number of links is one link per mode.
    let text = edited(&shipped_text("tree-16"), &[(split, "modes = { kind = \"round-robin\", count = 16 }")]);
    let s = load_text(&temp_dir("k16"), &text).unwrap();
    assert!(s.topology.modes.iter().all(|m| m.links.len() == 1));
}

#[test]
fn one_mode_per_link_is_bounded_by_the_mode_limit() {
    // 1024 followers on a bidirectional path: 2047 links, so 2047 modes > 1024.
    let e = tree16_error(
        "manymodes",
        &[
            ("followers = 16", "followers = 1024"),
            ("graph = { kind = \"tree\", branching = 2 }", "graph = { kind = \"bidirectional-path\" }"),
            ("modes = { kind = \"round-robin\", count = 4 }", "modes = { kind = \"one-per-link\" }"),
        ],
    );
    assert!(e.contains("`topology.modes` has 2047 modes, more than the 1024 allowed"), "{e}");
}

#[test]
fn followers_are_described_exactly_one_way() {
    let both = edited(
        &paper_text(),
        &[(
            PAPER_FOLLOWERS,
            &format!("{PAPER_FOLLOWERS}[formation]\nshape = \"column\"\nspacing = 10.0\nfollowers = 4\n"),
        )],
    );
    let e = error_of("both", &both);
    assert!(e.contains("`formation` and [[followers]] are both given"), "{e}");
    let neither = edited(&paper_text(), &[(PAPER_FOLLOWERS, "")]);
    let e = error_of("neither", &neither);
    assert!(e.contains("`followers` are missing") && e.contains("[formation]"), "{e}");
}

#[test]
fn modes_and_graph_go_together() {
    let e = tree16_error("nograph", &[("graph = { kind = \"tree\", branching = 2 }\n", "")]);
    assert!(e.contains("`topology.graph` is missing"), "{e}");
    let e = tree16_error("listed", &[("modes = { kind = \"round-robin\", count = 4 }", PAPER_MODES)]);
    assert!(e.contains("`topology.modes` lists links, but topology.graph generates them"), "{e}");
}

#[test]
fn listed_modes_that_miss_generated_followers_have_no_spanning_tree() {
    // The paper's four TDMA links cannot reach followers 5 and 6 of a generated formation.
    let text =
        edited(&paper_text(), &[(PAPER_FOLLOWERS, "[formation]\nshape = \"wedge\"\nspacing = 10.0\nfollowers = 6\n")]);
    let e = error_of("nospanning", &text);
    assert!(e.contains("no spanning tree rooted at the leader") && e.contains("[5, 6]"), "{e}");
}

#[test]
fn unknown_kinds_shapes_and_keys_are_named() {
    let e = tree16_error("star", &[("kind = \"tree\", branching = 2", "kind = \"star\"")]);
    assert!(e.contains("unknown variant `star`") && e.contains("random-tree"), "{e}");
    let e = tree16_error("circle", &[("shape = \"grid\"", "shape = \"circle\"")]);
    assert!(e.contains("unknown variant `circle`") && e.contains("wedge"), "{e}");
    let e = tree16_error("split", &[("kind = \"round-robin\"", "kind = \"tdma\"")]);
    assert!(e.contains("unknown variant `tdma`") && e.contains("one-per-link"), "{e}");
    let e = tree16_error("depth", &[("branching = 2 }", "branching = 2, depth = 3 }")]);
    assert!(e.contains("unknown field `depth`"), "{e}");
    let e = tree16_error("modesnum", &[("modes = { kind = \"round-robin\", count = 4 }", "modes = 4")]);
    assert!(e.contains("a list of modes") && e.contains("round-robin"), "{e}");
}
