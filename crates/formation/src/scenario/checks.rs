//! The checks every section uses: the one-line error of a key, TOML syntax errors with
//! the line a text editor shows, numbers in range, and arrays of the exact length.

use super::ScenarioError;
use serde::Serialize;

pub(super) fn invalid(file: &str, key: &str, problem: String) -> ScenarioError {
    ScenarioError::Invalid { file: file.into(), key: key.into(), problem }
}

/// `v` if it is finite and > 0, else the one-line error naming `key`.
pub(super) fn positive(file: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(file, key, format!("is {v}; it must be finite and > 0")))
    }
}

/// `v` if it is finite and ≥ 0, else the one-line error naming `key`.
pub(super) fn non_negative(file: &str, key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(file, key, format!("is {v}; it must be finite and ≥ 0")))
    }
}

/// The 1-based line of byte `offset` in `text`, as a text editor numbers it: one more
/// than the line feeds before it (an offset at the start of a line is on that line; a
/// `\r\n` file counts the same, its `\r` is not a line break of its own).
pub(super) fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    // Back to a character boundary: a span never splits one, but `text` is untrusted.
    let offset = (0..=offset).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
    text[..offset].matches('\n').count() + 1
}

/// A TOML error's line ([`line_of`] its span's start; 0 when TOML gives no span) and
/// its message on one line.
pub(crate) fn toml_error_line(text: &str, e: &toml::de::Error) -> (usize, String) {
    let line = e.span().map_or(0, |s| line_of(text, s.start));
    (line, e.message().trim().replace('\n', " "))
}

pub(crate) fn syntax(file: &str, text: &str, e: toml::de::Error) -> ScenarioError {
    let (line, message) = toml_error_line(text, &e);
    ScenarioError::Syntax { file: file.into(), line, message }
}

/// Checks that every array of the file has the length of the value it was read into:
/// serde reads a fixed-length array `[f64; N]` from the first N elements and silently
/// drops the rest.
pub(super) fn exact_lengths(
    file: &str,
    key: &str,
    in_file: &toml::Value,
    read: &toml::Value,
) -> Result<(), ScenarioError> {
    match (in_file, read) {
        (toml::Value::Table(a), toml::Value::Table(b)) => {
            for (k, va) in a {
                if let Some(vb) = b.get(k) {
                    let key = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
                    exact_lengths(file, &key, va, vb)?;
                }
            }
            Ok(())
        }
        (toml::Value::Array(a), toml::Value::Array(b)) => {
            if a.len() != b.len() {
                return Err(invalid(file, key, format!("has {} values; give exactly {}", a.len(), b.len())));
            }
            a.iter()
                .zip(b)
                .enumerate()
                .try_for_each(|(i, (va, vb))| exact_lengths(file, &format!("{key}[{i}]"), va, vb))
        }
        _ => Ok(()),
    }
}

/// [`exact_lengths`] of a whole file against what was deserialized from it.
pub(super) fn check_lengths<T: Serialize>(file: &str, text: &str, read: &T) -> Result<(), ScenarioError> {
    let in_file: toml::Value = toml::from_str(text).map_err(|e| syntax(file, text, e))?;
    match toml::Value::try_from(read) {
        Ok(read) => exact_lengths(file, "", &in_file, &read),
        // Only values TOML cannot hold fail to serialize; they came from TOML.
        Err(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_lengths_names_the_nested_key() {
        let in_file: toml::Value = toml::from_str("[a]\nb = [[1.0, 2.0], [1.0, 2.0, 3.0]]").unwrap();
        let read: toml::Value = toml::from_str("[a]\nb = [[1.0, 2.0], [1.0, 2.0]]").unwrap();
        let e = exact_lengths("f.toml", "", &in_file, &read).unwrap_err().to_string();
        assert_eq!(e, "f.toml: `a.b[1]` has 3 values; give exactly 2");
        assert!(exact_lengths("f.toml", "", &read, &read).is_ok());
    }

    #[test]
    fn line_of_counts_as_an_editor_does() {
        let text = "a = 1\r\nb = 2\n\nc = 3";
        // Offsets worked by hand: "a" at 0, "b" at 7 (after "a = 1\r\n"), the empty line
        // at 13, "c" at 14.
        assert_eq!([0, 5, 6, 7, 13, 14, 18].map(|o| line_of(text, o)), [1, 1, 1, 2, 3, 4, 4]);
        assert_eq!(line_of(text, 1000), 4, "past the end: the last line");
        assert_eq!(line_of("é\nx", 1), 1, "inside a character: its line");
    }

    #[test]
    fn syntax_error_at_a_line_start_names_that_line() {
        // An unknown key at the start of line 3: its span starts right after a '\n'.
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct T {
            a: i64,
            b: i64,
        }
        let text = "a = 1\nb = 2\nzz = 3\n";
        let e = toml::from_str::<T>(text).unwrap_err();
        let line = text.lines().position(|l| l.starts_with("zz")).unwrap() + 1;
        assert_eq!(toml_error_line(text, &e).0, line);
    }
}
