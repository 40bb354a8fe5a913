//! `formation-sim campaign` and `campaign-merge` (docs/campaigns.md): the file side of
//! `formation::campaign` — worker threads, the result file (resumable, shardable), the
//! certificate of each distinct parameter point, the summary.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use formation::campaign::{self, Agreement, Campaign, Outcome, RunResult, RunSpec, SEED_KEY};
use formation::control::ControlLaw;
use formation::files::CampaignFiles;
use formation::scenario::Scenario;
use formation::sim::{run_with, RunOptions};

/// Most worker threads.
pub const MAX_THREADS: usize = 256;

/// A shard `i/n`: the runs whose number is `i` modulo `n`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard {text:?}: give i/n with 0 ≤ i < n ≤ 100000, e.g. --shard 3/16");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || count > 100_000 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The result file of this shard in `out`.
    pub fn file_name(self) -> String {
        if self == Shard::ALL {
            "results.csv".into()
        } else {
            format!("results-{}-of-{}.csv", self.index, self.count)
        }
    }
}

/// FNV-1a of the texts a campaign's results depend on: a result file is resumed or
/// merged only with the same campaign, base scenario and vehicle.
fn fingerprint(files: &CampaignFiles) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let vehicle = format!("{:?}", files.vehicle);
    for text in [&files.campaign_text, &files.base_text, &vehicle] {
        for b in text.bytes().chain([0u8]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// The two header lines of every result file of a campaign (shard or not).
fn header(files: &CampaignFiles) -> (String, String) {
    let c = &files.campaign;
    (format!("# campaign: {}; runs {}; id {}", c.name, c.runs(), fingerprint(files)), RunResult::header(&c.keys()))
}

/// Parses `run` from a data line with the header's number of columns.
fn run_of(line: &str, columns: usize) -> Option<u64> {
    if line.split(',').count() != columns {
        return None;
    }
    line.split(',').next()?.parse().ok()
}

/// Reads a result file: its header lines and its complete data lines by run. A torn
/// last line (no newline: the process was killed while writing it) is dropped.
fn read_results(path: &Path) -> Result<(String, String, BTreeMap<u64, String>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut lines = complete.lines();
    let (first, head) = (lines.next().unwrap_or("").to_string(), lines.next().unwrap_or("").to_string());
    let columns = head.split(',').count();
    let mut rows = BTreeMap::new();
    for (k, line) in lines.enumerate() {
        let run = run_of(line, columns)
            .ok_or_else(|| anyhow::anyhow!("{}: line {}: not a result row of this header", path.display(), k + 3))?;
        if let Some(old) = rows.insert(run, line.to_string()) {
            if old != line {
                bail!("{}: run {run} appears twice with different results", path.display());
            }
        }
    }
    Ok((first, head, rows))
}

/// Writes a complete result file, rows sorted by run (via a temporary file and a
/// rename, so a kill never leaves it half written).
fn write_sorted(path: &Path, first: &str, head: &str, rows: &BTreeMap<u64, String>) -> Result<()> {
    let tmp = path.with_extension("csv.tmp");
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        writeln!(w, "{first}")?;
        writeln!(w, "{head}")?;
        for line in rows.values() {
            writeln!(w, "{line}")?;
        }
        w.flush()?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// The parameter point of a run: its values except the seed (one certificate each).
fn point_key(c: &Campaign, spec: &RunSpec) -> String {
    c.keys()
        .iter()
        .zip(&spec.values)
        .filter(|(k, _)| **k != SEED_KEY)
        .map(|(k, v)| format!("{k}={}", campaign::cell(v)))
        .collect::<Vec<_>>()
        .join(";")
}

/// Both phases of a run certified (the switching and the fixed union after it,
/// `certify::scenario::phases`). A problem the certifier refuses (too large, …) and a
/// modem channel beyond the certificate (`certify::scenario::channel_refusal`) are not
/// certified.
fn certified(s: &Scenario, law: ControlLaw) -> bool {
    verdict(s, law).is_ok()
}

/// [`certified`] with the reason when not: `Err` names the phase (or the channel) and why.
pub fn verdict(s: &Scenario, law: ControlLaw) -> std::result::Result<(), String> {
    if let Some(why) = certify::scenario::channel_refusal(s) {
        return Err(format!("the channel is beyond the certificate: {why}"));
    }
    if !law.has_eq28_loop() {
        // Not an eq.-(28) loop (the predictor): its own exact check, never the LMI.
        for (phase, v) in certify::scenario::predictor_verdicts(s) {
            v.map_err(|why| format!("{} phase ({} – {} s) not certified: {why}", phase.name, phase.from, phase.to))?;
        }
        return Ok(());
    }
    let p = certify::scenario::problem(s, law);
    for phase in certify::scenario::phases(s) {
        let o = certify::scenario::options(s, certify::Options { variant: phase.variant, ..Default::default() });
        match certify::certify(&p, &o) {
            Ok(c) => match c.verdict {
                certify::Verdict::Certified => {}
                certify::Verdict::NotCertified(why) => {
                    return Err(format!("{} phase ({} – {} s) not certified: {why}", phase.name, phase.from, phase.to))
                }
            },
            Err(e) => return Err(format!("{} phase: certification failed: {e}", phase.name)),
        }
    }
    Ok(())
}

/// Runs `jobs` on `threads` workers, handing each finished item to `done` on this
/// thread (in completion order).
fn parallel<T: Sync, R: Send>(
    jobs: &[T],
    threads: usize,
    work: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(R) -> Result<()>,
) -> Result<()> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::sync_channel::<R>(4 * threads);
    std::thread::scope(|scope| -> Result<()> {
        for _ in 0..threads.min(jobs.len()).max(1) {
            let tx = tx.clone();
            let (next, work) = (&next, &work);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(i) else { break };
                if tx.send(work(job)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut failed = None;
        for r in rx {
            if failed.is_none() {
                if let Err(e) = done(r) {
                    failed = Some(e);
                    // Make the workers stop taking jobs.
                    next.store(jobs.len(), Ordering::Relaxed);
                }
            }
        }
        failed.map_or(Ok(()), Err)
    })
}

/// Progress on a terminal: runs done, runs/s, time left.
struct Progress {
    tty: bool,
    start: Instant,
    total: usize,
    done: usize,
}

impl Progress {
    fn tick(&mut self) {
        self.done += 1;
        if !self.tty {
            return;
        }
        let secs = self.start.elapsed().as_secs_f64();
        let rate = self.done as f64 / secs.max(1e-9);
        let left = (self.total - self.done) as f64 / rate.max(1e-9);
        eprint!("\rcampaign: {}/{} runs, {rate:.1} runs/s, {left:.0} s left   ", self.done, self.total);
        if self.done == self.total {
            eprintln!();
        }
        let _ = std::io::stderr().flush();
    }
}

pub struct CampaignArgs {
    pub file: PathBuf,
    pub out: PathBuf,
    pub shard: Shard,
    pub threads: usize,
    /// Stop after this many new runs (the rest on the next invocation).
    pub max_runs: Option<u64>,
}

/// Exit code when certified runs did not converge (a soundness question).
pub const EXIT_CERTIFIED_NOT_CONVERGED: u8 = 3;

/// `formation-sim campaign`: returns the exit code (0, or 3 when a certified run did not
/// converge).
pub fn run_campaign(args: &CampaignArgs) -> Result<u8> {
    let files = formation::files::load_campaign(&args.file)?;
    let c = &files.campaign;
    if !(1..=MAX_THREADS).contains(&args.threads) {
        bail!("--threads {} must be from 1 to {MAX_THREADS}", args.threads);
    }
    let base_file = files.base_path.display().to_string();
    // Every parameter point's scenario is checked before anything is written or run.
    let mine: Vec<u64> = (args.shard.index..c.runs()).step_by(args.shard.count as usize).collect();
    let mut points: Vec<(String, RunSpec)> = Vec::new();
    let mut seen = HashSet::new();
    for &run in &mine {
        let spec = c.spec(run).expect("run in range");
        let key = point_key(c, &spec);
        if seen.insert(key.clone()) {
            c.scenario(&base_file, &files.base_text, &files.vehicle, &spec)?;
            points.push((key, spec));
        }
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join(args.shard.file_name());
    let (first, head) = header(&files);
    let mut rows = BTreeMap::new();
    if path.exists() {
        let (f, h, r) = read_results(&path)?;
        if f != first || h != head {
            bail!(
                "{} holds results of another campaign (or of an edited campaign, scenario or vehicle file): pass another --out or remove it",
                path.display()
            );
        }
        rows = r;
    }
    // Rewrite what is complete (drops a torn last line), then append.
    write_sorted(&path, &first, &head, &rows)?;
    let mut todo: Vec<RunSpec> =
        mine.iter().filter(|r| !rows.contains_key(r)).map(|&r| c.spec(r).expect("run in range")).collect();
    if let Some(m) = args.max_runs {
        todo.truncate(m as usize);
    }
    // One certificate per parameter point that still has runs to do.
    let needed: HashSet<String> = todo.iter().map(|spec| point_key(c, spec)).collect();
    points.retain(|(key, _)| needed.contains(key));
    let certifying = Instant::now();
    let verdicts = Mutex::new(HashMap::new());
    parallel(
        &points,
        args.threads,
        |(key, spec)| {
            let s = c.scenario(&base_file, &files.base_text, &files.vehicle, spec).expect("checked above");
            (key.clone(), certified(&s, c.controller))
        },
        |(key, v)| {
            verdicts.lock().expect("not poisoned").insert(key, v);
            Ok(())
        },
    )?;
    let verdicts = verdicts.into_inner().expect("not poisoned");
    let certified_in = certifying.elapsed().as_secs_f64();
    let mut file = std::fs::OpenOptions::new().append(true).open(&path)?;
    let mut progress =
        Progress { tty: std::io::stderr().is_terminal(), start: Instant::now(), total: todo.len(), done: 0 };
    let options = RunOptions { record: false, diverged_error: c.outcome.diverged_error };
    parallel(
        &todo,
        args.threads,
        |spec| {
            let s = c.scenario(&base_file, &files.base_text, &files.vehicle, spec).expect("checked above");
            let out = run_with(&s, c.controller, options, |_, _| {});
            campaign::result(spec, verdicts[&point_key(c, spec)], &out)
        },
        |r| {
            // One write per line, flushed: a kill loses at most the line being written.
            let line = r.line();
            file.write_all(format!("{line}\n").as_bytes())?;
            file.flush()?;
            rows.insert(r.run, line);
            progress.tick();
            Ok(())
        },
    )?;
    drop(file);
    let secs = progress.start.elapsed().as_secs_f64();
    eprintln!(
        "campaign: {} new runs in {secs:.2} s ({:.1} runs/s on {} threads), after certifying {} distinct parameter points in {:.2} s",
        todo.len(),
        todo.len() as f64 / secs.max(1e-9),
        args.threads,
        points.len(),
        certified_in
    );
    let complete = mine.iter().all(|r| rows.contains_key(r));
    if !complete {
        eprintln!(
            "campaign: {} of {} runs of this shard done; run the same command again to continue",
            mine.iter().filter(|r| rows.contains_key(r)).count(),
            mine.len()
        );
        return Ok(0);
    }
    // Complete: the file in run order, so an interrupted campaign ends byte-identical to
    // an uninterrupted one.
    write_sorted(&path, &first, &head, &rows)?;
    summarize(&path, c, &rows, &args.out)
}

/// Agreement table and outcome counts of complete results; exit code.
fn summarize(path: &Path, c: &Campaign, rows: &BTreeMap<u64, String>, out: &Path) -> Result<u8> {
    let columns = c.keys().len();
    let mut agreement = Agreement::default();
    for line in rows.values() {
        let cols: Vec<&str> = line.split(',').collect();
        let certified = cols[1 + columns] == "true";
        // Rows this runner wrote itself (read back after the fingerprint check).
        let outcome = Outcome::parse(cols[2 + columns]).unwrap_or(Outcome::Diverged);
        agreement.add(&RunResult {
            run: 0,
            values: vec![],
            certified,
            outcome,
            convergence_time: None,
            steady_state_error: None,
            final_error: None,
            max_error: 0.0,
            diverged_at: None,
        });
    }
    let text = format!(
        "# Campaign {} ({} runs)\n\nResults: {}\n\nCertificate (both phases) against the simulated outcome, runs:\n\n{}",
        c.name,
        rows.len(),
        path.display(),
        agreement.markdown()
    );
    let summary = out.join(
        path.file_name()
            .map_or("summary.md".into(), |n| n.to_string_lossy().replace("results", "summary").replace(".csv", ".md")),
    );
    std::fs::write(&summary, &text).with_context(|| format!("writing {}", summary.display()))?;
    println!("{text}");
    let bad = agreement.certified_not_converged();
    if bad > 0 {
        eprintln!(
            "campaign: {bad} certified runs did not converge within their run: look at each (a run too short for slow gains, or a soundness bug to chase; docs/campaigns.md)"
        );
        return Ok(EXIT_CERTIFIED_NOT_CONVERGED);
    }
    Ok(0)
}

/// `formation-sim campaign-merge`: joins shard files of one campaign into `out`.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<()> {
    if inputs.is_empty() {
        bail!("give the shard files to merge, e.g. campaign-merge out/results-*-of-*.csv --out merged.csv");
    }
    let mut merged: Option<(String, String, BTreeMap<u64, String>)> = None;
    for path in inputs {
        let (f, h, rows) = read_results(path)?;
        match &mut merged {
            None => merged = Some((f, h, rows)),
            Some((mf, mh, mrows)) => {
                if &f != mf || &h != mh {
                    bail!("{} is a result file of another campaign than {}", path.display(), inputs[0].display());
                }
                for (run, line) in rows {
                    if let Some(old) = mrows.insert(run, line.clone()) {
                        if old != line {
                            bail!("run {run} has different results in {} and an earlier file", path.display());
                        }
                    }
                }
            }
        }
    }
    let (first, head, rows) = merged.expect("at least one input");
    let total: u64 = first
        .split("; runs ")
        .nth(1)
        .and_then(|r| r.split(';').next())
        .and_then(|n| n.trim().parse().ok())
        .ok_or_else(|| anyhow::anyhow!("{}: line 1 is not a campaign header", inputs[0].display()))?;
    let missing: Vec<u64> = (0..total).filter(|r| !rows.contains_key(r)).take(6).collect();
    if !missing.is_empty() {
        let n = total - rows.len() as u64;
        bail!("{n} of {total} runs are missing (first: {missing:?}): merge every shard, each complete");
    }
    if let Some(extra) = rows.keys().find(|&&r| r >= total) {
        bail!("run {extra} is beyond the campaign's {total} runs");
    }
    write_sorted(out, &first, &head, &rows)
}
