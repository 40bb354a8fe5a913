//! `formation-figures campaign RESULTS.csv`: reads a campaign's result file
//! (`formation-sim campaign` or `campaign-merge`), prints the agreement table of the
//! certificate against the simulated outcomes, and draws the campaign figures
//! (campaign_plots.rs).

use anyhow::{anyhow, bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The columns after the varied keys (what `formation-sim campaign` writes).
pub use formation::campaign::METRIC_COLUMNS;

/// A result file larger than this is refused rather than read into memory (a campaign
/// of a million runs is about 100 MB).
const MAX_FILE_BYTES: u64 = 512 << 20;

/// A run's observed outcome (the result file's names), and the seed key.
pub use formation::campaign::{Outcome, SEED_KEY};

/// The value of a varied key in one run: a number, or any other TOML value as the
/// campaign writes it (`true`, `tdma`).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Number(f64),
    Text(String),
}

impl Value {
    fn parse(text: &str) -> Value {
        match text.parse::<f64>() {
            Ok(x) if x.is_finite() => Value::Number(x),
            _ => Value::Text(text.to_string()),
        }
    }

    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Number(x) => Some(*x),
            Value::Text(_) => None,
        }
    }

    /// Numbers in ascending order, then texts in alphabetical order.
    fn order(&self, other: &Value) -> std::cmp::Ordering {
        use std::cmp::Ordering::{Greater, Less};
        match (self, other) {
            (Value::Number(a), Value::Number(b)) => a.total_cmp(b),
            (Value::Number(_), Value::Text(_)) => Less,
            (Value::Text(_), Value::Number(_)) => Greater,
            (Value::Text(a), Value::Text(b)) => a.cmp(b),
        }
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Number(x) => write!(f, "{x}"),
            Value::Text(t) => f.write_str(t),
        }
    }
}

/// One row of the result file.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub id: u64,
    /// Its line in the file, for error messages.
    pub line: usize,
    /// Values of the varied keys, in header order.
    pub params: Vec<Value>,
    pub certified: bool,
    pub outcome: Outcome,
    pub convergence_time_s: Option<f64>,
    pub steady_state_error_m: Option<f64>,
}

/// A whole result file.
pub struct Results {
    pub name: String,
    /// The varied scenario keys in dotted TOML form, in header order.
    pub keys: Vec<String>,
    pub runs: Vec<RunResult>,
}

impl Results {
    pub fn key_index(&self, key: &str) -> Option<usize> {
        self.keys.iter().position(|k| k == key)
    }

    /// Indices of the varied keys that define a parameter point (all but the seed).
    pub fn point_keys(&self) -> Vec<usize> {
        (0..self.keys.len()).filter(|&i| self.keys[i] != SEED_KEY).collect()
    }

    pub fn count(&self, outcome: Outcome) -> usize {
        self.runs.iter().filter(|r| r.outcome == outcome).count()
    }
}

/// Runs grouped by the values of some keys, in ascending order of those values.
pub struct Group<'a> {
    pub values: Vec<Value>,
    pub runs: Vec<&'a RunResult>,
}

impl Group<'_> {
    pub fn worst_outcome(&self) -> Outcome {
        self.runs.iter().map(|r| r.outcome).max().expect("a group has runs")
    }

    /// How many of the group's runs the certificate accepted.
    pub fn certified_runs(&self) -> usize {
        self.runs.iter().filter(|r| r.certified).count()
    }
}

/// Groups the runs by the values of the keys at `indices` (an empty list gives one group).
pub fn group_by<'a>(results: &'a Results, indices: &[usize]) -> Vec<Group<'a>> {
    let values = |r: &RunResult| indices.iter().map(|&i| r.params[i].clone()).collect::<Vec<Value>>();
    let order = |a: &[Value], b: &[Value]| {
        a.iter().zip(b).map(|(x, y)| x.order(y)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal)
    };
    let mut keyed: Vec<(Vec<Value>, &RunResult)> = results.runs.iter().map(|r| (values(r), r)).collect();
    // Stable: runs keep their id order inside a group.
    keyed.sort_by(|a, b| order(&a.0, &b.0));
    let mut groups: Vec<Group<'a>> = Vec::new();
    for (v, run) in keyed {
        match groups.last_mut() {
            Some(g) if order(&g.values, &v).is_eq() => g.runs.push(run),
            _ => groups.push(Group { values: v, runs: vec![run] }),
        }
    }
    groups
}

/// Where a value came from, for error messages.
struct Cell<'a> {
    file: &'a Path,
    line: usize,
    column: usize,
    name: &'a str,
}

impl Cell<'_> {
    fn error(&self, what: impl std::fmt::Display) -> anyhow::Error {
        anyhow!("{}: line {}, column {} (`{}`): {what}", self.file.display(), self.line, self.column, self.name)
    }

    fn number(&self, text: &str) -> Result<f64> {
        let value: f64 = text.parse().map_err(|_| self.error(format_args!("`{text}` is not a number")))?;
        if value.is_nan() {
            return Err(self.error("NaN is not a value; the campaign writes empty cells for \"none\""));
        }
        Ok(value)
    }

    fn finite(&self, text: &str) -> Result<f64> {
        let value = self.number(text)?;
        if !value.is_finite() {
            return Err(self.error(format_args!("`{text}` is not a finite number")));
        }
        Ok(value)
    }

    /// An optional time (s) or error (m): empty, or a number ≥ 0 (an error may be `inf`).
    fn optional(&self, text: &str, infinite_allowed: bool) -> Result<Option<f64>> {
        if text.is_empty() {
            return Ok(None);
        }
        let value = if infinite_allowed { self.number(text)? } else { self.finite(text)? };
        if value < 0.0 {
            return Err(self.error(format_args!("`{text}` is negative; times and errors are ≥ 0")));
        }
        Ok(Some(value))
    }
}

/// `gains.alpha`, `channel.delay.amplitude`: dotted TOML bare keys.
fn is_dotted_key(key: &str) -> bool {
    !key.is_empty()
        && key
            .split('.')
            .all(|part| !part.is_empty() && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'))
}

/// Reads and checks a result file; every defect is one error naming file, line and column.
pub fn read_results(path: &Path) -> Result<Results> {
    let size = std::fs::metadata(path).with_context(|| format!("cannot read {}", path.display()))?.len();
    if size > MAX_FILE_BYTES {
        bail!(
            "{}: {} MB is more than the {} MB this command reads; draw a shard's results-<i>-of-<n>.csv instead",
            path.display(),
            size >> 20,
            MAX_FILE_BYTES >> 20
        );
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_results(path, &text)
}

fn parse_results(path: &Path, text: &str) -> Result<Results> {
    let file = path.display();
    let mut lines = text.split('\n').map(|l| l.strip_suffix('\r').unwrap_or(l)).enumerate().map(|(k, l)| (k + 1, l));
    let comment = lines.next().map(|(_, l)| l).unwrap_or("");
    let Some(comment) = comment.strip_prefix("# ") else {
        bail!(
            "{file}: line 1, column 1: expected the comment line `# campaign: <name>`; is this a result file of \
             `formation-sim campaign`?"
        );
    };
    // `# campaign: NAME; runs N; id F` (formation-sim): the name is up to the first `;`.
    let name = comment.strip_prefix("campaign: ").unwrap_or(comment);
    let name = name.split(';').next().unwrap_or(name).trim().to_string();

    let Some((_, header)) = lines.next() else {
        bail!("{file}: line 2: the header line is missing; the file ends after its comment");
    };
    let (columns, k, keys) = parse_header(path, header)?;

    // A running campaign appends rows as runs finish (in any order) and sorts them when
    // complete; a kill can leave its last line cut off, without a newline.
    let last_line = text.split('\n').count();
    let torn = !text.is_empty() && !text.ends_with('\n');
    let mut runs: Vec<RunResult> = Vec::new();
    for (line, row) in lines {
        if row.is_empty() {
            continue;
        }
        // A last line without its newline may parse and still be cut (`1016,` of
        // `1016,167`): formation-sim drops it too, and writes it again on resume.
        if torn && line == last_line {
            eprintln!("note: {file}: line {line} is cut off (no newline; is the campaign still writing?); left out");
            continue;
        }
        runs.push(parse_row(path, &columns, k, line, row)?);
    }
    runs.sort_by_key(|r| r.id);
    if let Some(w) = runs.windows(2).find(|w| w[0].id == w[1].id) {
        let (first, second) = if w[0].line < w[1].line { (&w[0], &w[1]) } else { (&w[1], &w[0]) };
        bail!(
            "{file}: line {}, column 1 (`run`): run {} again (first on line {}); each run appears once",
            second.line,
            second.id,
            first.line
        );
    }
    if runs.is_empty() {
        bail!("{file}: holds no runs (only its header); run the campaign first, or wait for its first results");
    }
    Ok(Results { name, keys, runs })
}

/// The header line (line 2): `run`, the varied keys, the metric columns. Returns the
/// columns, how many keys vary, and the keys.
fn parse_header<'a>(path: &Path, header: &'a str) -> Result<(Vec<&'a str>, usize, Vec<String>)> {
    let file = path.display();
    let columns: Vec<&str> = header.split(',').collect();
    let expected = || format!("run,<varied keys>,{}", METRIC_COLUMNS.join(","));
    if columns[0] != "run" {
        bail!(
            "{file}: line 2, column 1: header starts with `{}`, expected `run` (the header is {})",
            columns[0],
            expected()
        );
    }
    if columns.len() < 1 + METRIC_COLUMNS.len() {
        bail!(
            "{file}: line 2: header has {} columns, expected at least {} ({})",
            columns.len(),
            1 + METRIC_COLUMNS.len(),
            expected()
        );
    }
    let k = columns.len() - 1 - METRIC_COLUMNS.len();
    for (j, want) in METRIC_COLUMNS.iter().enumerate() {
        let got = columns[1 + k + j];
        if got != *want {
            bail!(
                "{file}: line 2, column {}: header has `{got}` where `{want}` belongs (the header is {})",
                2 + k + j,
                expected()
            );
        }
    }
    let keys: Vec<String> = columns[1..1 + k].iter().map(|s| s.to_string()).collect();
    for (j, key) in keys.iter().enumerate() {
        if !is_dotted_key(key) || METRIC_COLUMNS.contains(&key.as_str()) || key == "run" {
            bail!(
                "{file}: line 2, column {}: `{key}` is not a scenario key in dotted TOML form (like `gains.alpha`)",
                j + 2
            );
        }
        if keys[..j].contains(key) {
            bail!("{file}: line 2, column {}: key `{key}` appears twice in the header", j + 2);
        }
    }

    Ok((columns, k, keys))
}

/// One data line, checked against the header's `columns` (`k` varied keys).
fn parse_row(path: &Path, columns: &[&str], k: usize, line: usize, row: &str) -> Result<RunResult> {
    let file = path.display();
    let fields: Vec<&str> = row.split(',').collect();
    if fields.len() < columns.len() {
        bail!(
            "{file}: line {line}, column {} (`{}`): missing; the line has {} fields where the header has {} columns \
             (a truncated line?)",
            fields.len() + 1,
            columns[fields.len()],
            fields.len(),
            columns.len()
        );
    }
    if fields.len() > columns.len() {
        bail!(
            "{file}: line {line}, column {}: {} fields where the header has {} columns",
            columns.len() + 1,
            fields.len(),
            columns.len()
        );
    }
    let cell = |column: usize| Cell { file: path, line, column: column + 1, name: columns[column] };
    let id: u64 = fields[0].parse().map_err(|_| cell(0).error(format_args!("`{}` is not a run number", fields[0])))?;
    let params = fields[1..1 + k].iter().map(|f| Value::parse(f)).collect();
    let m = 1 + k;
    let certified = match fields[m] {
        "true" => true,
        "false" => false,
        other => return Err(cell(m).error(format_args!("`{other}` is neither `true` nor `false`"))),
    };
    let outcome = match Outcome::parse(fields[m + 1]) {
        Some(o) => o,
        None => {
            let other = fields[m + 1];
            return Err(
                cell(m + 1).error(format_args!("unknown outcome `{other}`; use converged, bounded or diverged"))
            );
        }
    };
    let convergence_time_s = cell(m + 2).optional(fields[m + 2], false)?;
    let steady_state_error_m = cell(m + 3).optional(fields[m + 3], true)?;
    cell(m + 4).optional(fields[m + 4], true)?;
    cell(m + 5).optional(fields[m + 5], true)?;
    cell(m + 6).optional(fields[m + 6], false)?;
    // The verdict's kind (`certify::Reason::kind`): empty exactly when certified.
    let refusal = fields[m + 7];
    if certified != refusal.is_empty() {
        return Err(cell(m + 7).error(if certified {
            format!("a certified run with a refusal `{refusal}`; a certified run's refusal is empty")
        } else {
            "a run not certified without its refusal kind (e.g. `infeasible`)".to_string()
        }));
    }
    if outcome == Outcome::Converged && convergence_time_s.is_none() {
        return Err(cell(m + 2).error("a converged run without a convergence time"));
    }
    Ok(RunResult { id, line, params, certified, outcome, convergence_time_s, steady_state_error_m })
}

/// Checks that every run holds a number for the key at `index` (the map's axes need
/// them); names the first cell that does not.
pub fn require_numbers(path: &Path, results: &Results, index: usize) -> Result<()> {
    match results.runs.iter().find(|r| r.params[index].number().is_none()) {
        None => Ok(()),
        Some(r) => Err(anyhow!(
            "{}: line {}, column {} (`{}`): `{}` is not a number; the (α, β) map needs numbers",
            path.display(),
            r.line,
            index + 2,
            results.keys[index],
            r.params[index]
        )),
    }
}

/// The agreement of the certificate with the simulated outcomes, counting runs.
pub struct Agreement {
    pub certified_converged: usize,
    pub certified_not_converged: Vec<u64>,
    pub uncertified_converged: usize,
    pub uncertified_bounded: usize,
    pub uncertified_diverged: usize,
}

pub fn agreement(results: &Results) -> Agreement {
    let mut a = Agreement {
        certified_converged: 0,
        certified_not_converged: Vec::new(),
        uncertified_converged: 0,
        uncertified_bounded: 0,
        uncertified_diverged: 0,
    };
    for r in &results.runs {
        match (r.certified, r.outcome) {
            (true, Outcome::Converged) => a.certified_converged += 1,
            (true, _) => a.certified_not_converged.push(r.id),
            (false, Outcome::Converged) => a.uncertified_converged += 1,
            (false, Outcome::Bounded) => a.uncertified_bounded += 1,
            (false, Outcome::Diverged) => a.uncertified_diverged += 1,
        }
    }
    a
}

/// The agreement table as Markdown (a heading, the table, and a warning line when the
/// certificate accepted a run that did not converge).
pub fn agreement_markdown(results: &Results) -> String {
    let a = agreement(results);
    let mut text = format!("## Agreement: campaign {} ({} runs)\n\n", results.name, results.runs.len());
    text += "| certificate | simulated outcome | runs |\n|---|---|---:|\n";
    let rows = [
        ("certified", "converged", a.certified_converged),
        ("certified", "not converged", a.certified_not_converged.len()),
        ("not certified", "converged", a.uncertified_converged),
        ("not certified", "bounded", a.uncertified_bounded),
        ("not certified", "diverged", a.uncertified_diverged),
    ];
    for (cert, outcome, n) in rows {
        let _ = writeln!(text, "| {cert} | {outcome} | {n} |");
    }
    if !a.certified_not_converged.is_empty() {
        const SHOWN: usize = 20;
        let ids: Vec<String> = a.certified_not_converged.iter().take(SHOWN).map(|id| id.to_string()).collect();
        let more = a.certified_not_converged.len().saturating_sub(SHOWN);
        let _ = write!(
            text,
            "\n**{} certified run(s) did not converge within the run: look at each (a run too short for slow \
             gains, or a soundness bug to chase).** Runs: {}",
            a.certified_not_converged.len(),
            ids.join(", ")
        );
        if more > 0 {
            let _ = write!(text, " and {more} more");
        }
        text += "\n";
    }
    text
}

/// `formation-figures campaign RESULTS.csv [--out DIR]`.
pub fn run(results_path: &Path, out: Option<&Path>) -> Result<()> {
    let results = read_results(results_path)?;
    // Everything is checked before anything is written.
    if let (Some(a), Some(b)) = (results.key_index("gains.alpha"), results.key_index("gains.beta")) {
        require_numbers(results_path, &results, a)?;
        require_numbers(results_path, &results, b)?;
    }
    super::load_font()?;
    let out: PathBuf = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| results_path.parent().unwrap_or_else(|| Path::new("")).join("figures"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let table = agreement_markdown(&results);
    let made = super::campaign_plots::draw_all(&results, &out)?;
    write_report(&results, results_path, &out, &table, &made)?;
    print!("{table}");
    eprintln!("{} campaign figures (PNG and SVG) and report.md in {}/", made.len(), out.display());
    Ok(())
}

fn write_report(results: &Results, path: &Path, out: &Path, table: &str, figures: &[String]) -> Result<()> {
    let mut text =
        format!("# Campaign report: {}\n\nFrom `{}`: {} runs", results.name, path.display(), results.runs.len());
    if results.keys.is_empty() {
        text += ", no varied key.\n\n";
    } else {
        let keys: Vec<String> = results.keys.iter().map(|k| format!("`{k}`")).collect();
        let _ = write!(text, " varying {}.\n\n", keys.join(", "));
    }
    text += table;
    text += "\n## Figures\n\n";
    for f in figures {
        let _ = write!(text, "### {f}\n\n![{f}]({f}.png)\n\n");
    }
    let report = out.join("report.md");
    std::fs::write(&report, text).with_context(|| format!("cannot write {}", report.display()))?;
    Ok(())
}
