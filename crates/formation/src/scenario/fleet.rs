//! The followers: `[[followers]]` one by one (id, offset), or `[formation]` (N at the
//! slots of a shape, docs/model.md "Generated topologies and shapes"); exactly one.

use super::checks::invalid;
use super::{limits, ScenarioError};
use crate::generate::Shape;
use crate::Vector5;
use serde::{Deserialize, Serialize};

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFollower {
    id: usize,
    /// Desired (north, east, down) displacement from the leader (m); a list, not an
    /// array, so that a wrong length is an error rather than silently cut.
    offset: Vec<f64>,
}

/// `[formation]`: N followers at the slots of a shape.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFormation {
    shape: Shape,
    /// Distance between neighbouring slots (m).
    spacing: f64,
    /// N; signed so that a negative count reaches the one-line check.
    followers: i64,
}

/// The offsets of vehicles 0..=N from the leader (index 0, the leader, is zero), from
/// whichever of the two descriptions the file gives.
pub(super) fn offsets(
    file: &str,
    followers: Option<&[RawFollower]>,
    formation: Option<&RawFormation>,
) -> Result<Vec<Vector5>, ScenarioError> {
    match (followers, formation) {
        (Some(list), None) => listed(file, list),
        (None, Some(f)) => f.offsets(file),
        (Some(_), Some(_)) => Err(invalid(
            file,
            "formation",
            "and [[followers]] are both given; describe the followers one way: [[followers]] tables (id, offset) or [formation] (shape, spacing, followers)".into(),
        )),
        (None, None) => Err(invalid(
            file,
            "followers",
            "are missing; add [[followers]] tables (id, offset) or a [formation] section (shape, spacing, followers)".into(),
        )),
    }
}

/// `[[followers]]`: ids 1..=N, each once, each with a finite 3-vector offset.
fn listed(file: &str, list: &[RawFollower]) -> Result<Vec<Vector5>, ScenarioError> {
    let bad = |key: &str, problem: String| invalid(file, key, problem);
    let n = list.len();
    if n == 0 {
        return Err(bad("followers", "is empty; add [[followers]] entries with id 1..=N".into()));
    }
    if n > limits::MAX_FOLLOWERS {
        return Err(bad(
            "followers",
            format!(
                "has {n} entries, more than the {} followers a formation may have (docs/model.md, Scenario limits)",
                limits::MAX_FOLLOWERS
            ),
        ));
    }
    let mut offsets = vec![None; n + 1];
    offsets[0] = Some(Vector5::zeros());
    for f in list {
        if f.id == 0 || f.id > n {
            return Err(bad(
                "followers.id",
                format!("{} is not a follower id: with {n} followers the ids are 1..={n} (0 is the leader)", f.id),
            ));
        }
        if offsets[f.id].is_some() {
            return Err(bad("followers.id", format!("{} appears twice; give each follower one entry", f.id)));
        }
        let [north, east, down] = f.offset[..] else {
            return Err(bad(
                "followers.offset",
                format!("of follower {} has {} values; give exactly 3: [north, east, down] in m", f.id, f.offset.len()),
            ));
        };
        if f.offset.iter().any(|x| !x.is_finite()) {
            return Err(bad("followers.offset", format!("of follower {} is not finite", f.id)));
        }
        offsets[f.id] = Some(Vector5::new(north, east, down, 0.0, 0.0));
    }
    // n entries, ids 1..=n, none twice: every slot is filled.
    Ok(offsets.into_iter().map(|o| o.expect("all ids seen")).collect())
}

impl RawFormation {
    /// N in 1..=MAX_FOLLOWERS at a finite, positive spacing whose slots stay finite.
    fn offsets(&self, file: &str) -> Result<Vec<Vector5>, ScenarioError> {
        if self.followers < 1 || self.followers as u64 > limits::MAX_FOLLOWERS as u64 {
            return Err(invalid(
                file,
                "formation.followers",
                format!(
                    "is {}; give the number of followers N, 1..={} (docs/model.md, Scenario limits)",
                    self.followers,
                    limits::MAX_FOLLOWERS
                ),
            ));
        }
        let n = self.followers as usize;
        let spacing = self.spacing;
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(invalid(file, "formation.spacing", format!("is {spacing}; it must be finite and > 0 (m)")));
        }
        let offsets = self.shape.offsets(n, spacing);
        if offsets.iter().any(|d| !d.iter().all(|x| x.is_finite())) {
            return Err(invalid(
                file,
                "formation.spacing",
                format!(
                    "is {spacing:e} m: the farthest of {n} slots would not be a finite offset; give a smaller spacing"
                ),
            ));
        }
        Ok(offsets)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct File {
        followers: Option<Vec<RawFollower>>,
        formation: Option<RawFormation>,
    }

    fn offsets_of(text: &str) -> Result<Vec<Vector5>, ScenarioError> {
        let f: File = toml::from_str(text).unwrap();
        offsets("s.toml", f.followers.as_deref(), f.formation.as_ref())
    }

    fn key_of(e: ScenarioError) -> String {
        match e {
            ScenarioError::Invalid { key, .. } => key,
            other => panic!("not a key's error: {other}"),
        }
    }

    const TWO: &str =
        "[[followers]]\nid = 2\noffset = [0.0, -5.0, 1.0]\n[[followers]]\nid = 1\noffset = [-5.0, 0.0, 0.0]\n";

    #[test]
    fn listed_followers_land_at_their_ids_in_any_order() {
        let o = offsets_of(TWO).unwrap();
        assert_eq!(
            o,
            [Vector5::zeros(), Vector5::new(-5.0, 0.0, 0.0, 0.0, 0.0), Vector5::new(0.0, -5.0, 1.0, 0.0, 0.0)]
        );
    }

    #[test]
    fn bad_followers_name_their_key() {
        for (from, to, key) in [
            ("id = 2", "id = 3", "followers.id"),
            ("id = 2", "id = 1", "followers.id"),
            ("id = 2", "id = 0", "followers.id"),
            ("[0.0, -5.0, 1.0]", "[0.0, -5.0]", "followers.offset"),
            ("[0.0, -5.0, 1.0]", "[0.0, -5.0, nan]", "followers.offset"),
        ] {
            assert_eq!(key_of(offsets_of(&TWO.replace(from, to)).unwrap_err()), key, "{to}");
        }
        assert_eq!(key_of(offsets_of("").unwrap_err()), "followers");
        assert_eq!(key_of(offsets_of("followers = []").unwrap_err()), "followers");
    }

    #[test]
    fn a_formation_gives_n_slots_and_refuses_a_second_description() {
        let f = "[formation]\nshape = \"column\"\nspacing = 10.0\nfollowers = 3\n";
        assert_eq!(offsets_of(f).unwrap().len(), 4, "leader + 3");
        assert_eq!(
            key_of(offsets_of(&f.replace("followers = 3", "followers = 0")).unwrap_err()),
            "formation.followers"
        );
        assert_eq!(
            key_of(offsets_of(&f.replace("spacing = 10.0", "spacing = -1.0")).unwrap_err()),
            "formation.spacing"
        );
        assert_eq!(key_of(offsets_of(&format!("{TWO}{f}")).unwrap_err()), "formation");
    }
}
