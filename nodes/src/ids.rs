//! `auv-node --ids LIST`: which vehicles one process hosts (composition,
//! docs/distributed.md "Many vehicles in one process"). A list is ids and ranges,
//! `1-16` or `1,3,5-8`; id 0 is the leader, every other id a follower.

/// An inclusive range of ids, as written (`5-8` → (5, 8); `3` → (3, 3)).
pub type Range = (usize, usize);

/// A parsed `--ids` value (a newtype, so that clap takes it as one value).
#[derive(Clone, Debug, PartialEq)]
pub struct List(pub Vec<Range>);

/// clap's value parser of `--ids`.
pub fn parse_list(text: &str) -> Result<List, String> {
    parse(text).map(List)
}

/// Parses a list as written, without knowing the scenario (clap's value parser).
/// Errors are one sentence naming the problem and the fix.
pub fn parse(text: &str) -> Result<Vec<Range>, String> {
    const FORM: &str = "write vehicle ids and ranges like 1-16 or 1,3,5-8";
    if text.trim().is_empty() {
        return Err(format!("the list is empty: {FORM}"));
    }
    let id = |s: &str| -> Result<usize, String> {
        let s = s.trim();
        if s.is_empty() {
            return Err(format!("an entry of {text:?} is empty: {FORM}"));
        }
        s.parse::<usize>().map_err(|_| format!("{s:?} is not a vehicle id (0, 1, 2, …): {FORM}"))
    };
    text.split(',')
        .map(|item| match item.split_once('-') {
            Some((a, b)) => {
                let (lo, hi) = (id(a)?, id(b)?);
                if lo > hi {
                    return Err(format!("the range {lo}-{hi} is reversed: write the lower id first ({hi}-{lo})"));
                }
                Ok((lo, hi))
            }
            None => id(item).map(|v| (v, v)),
        })
        .collect()
}

/// The ids of `ranges` in the order written, checked against a scenario of `vehicles`
/// vehicles (0 … vehicles − 1): every id in it, none twice. So a list never asks for
/// more vehicles than the scenario has, and nothing is expanded before its bound is
/// checked (`--ids 1-1000000000` is refused, not allocated).
pub fn expand(ranges: &[Range], vehicles: usize) -> Result<Vec<usize>, String> {
    let mut seen = vec![false; vehicles];
    let mut ids = Vec::new();
    for &(lo, hi) in ranges {
        if hi >= vehicles {
            return Err(format!(
                "--ids: vehicle {hi} is not in the scenario: it has vehicles 0 (leader) to {}",
                vehicles.saturating_sub(1)
            ));
        }
        for (v, listed) in seen.iter_mut().enumerate().take(hi + 1).skip(lo) {
            if std::mem::replace(listed, true) {
                return Err(format!("--ids: vehicle {v} is listed twice: list each vehicle once"));
            }
            ids.push(v);
        }
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_ranges_parse_in_order() {
        assert_eq!(parse("1-16").unwrap(), vec![(1, 16)]);
        assert_eq!(parse("1,3,5-8").unwrap(), vec![(1, 1), (3, 3), (5, 8)]);
        assert_eq!(parse(" 0 , 2-2").unwrap(), vec![(0, 0), (2, 2)]);
        assert_eq!(expand(&parse("4,1-2").unwrap(), 5).unwrap(), vec![4, 1, 2]);
    }

    #[test]
    fn bad_lists_are_refused_with_the_fix() {
        for (text, says) in [
            ("", "empty"),
            ("  ", "empty"),
            ("1,,3", "empty"),
            ("4-1", "reversed"),
            ("a", "not a vehicle id"),
            ("-3", "empty"),
            ("1-", "empty"),
            ("1-2-3", "not a vehicle id"),
        ] {
            let e = parse(text).unwrap_err();
            assert!(e.contains(says), "{text:?}: {e}");
        }
        assert!(expand(&[(1, 5)], 5).unwrap_err().contains("vehicle 5 is not in the scenario"));
        assert!(expand(&[(1, 1_000_000_000)], 5).unwrap_err().contains("not in the scenario"));
        assert!(expand(&[(1, 3), (2, 2)], 5).unwrap_err().contains("vehicle 2 is listed twice"));
    }
}
