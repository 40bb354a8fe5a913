//! Sweeps over the certificate (docs §9): largest certified `h_d`, certified
//! gain intervals, and the (α, β) region map. Parallel with `std::thread::scope`.
//!
//! Each search assumes the certified set along the searched line is an
//! interval containing the starting point (it is for the default sets as the
//! region map shows; it is not a theorem). Every returned bound is itself a
//! certified point and the returned first failure lies within the resolution of
//! it: the search keeps a bracket `(a certified, b not certified)` and only
//! stops when `|b − a| ≤ tol`. Points are placed where the margin's decay predicts
//! the boundary (one helper, [`boundary`], for every search), never trusted: the
//! verdicts decide.

use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::{certify, CertifyError, CertifyProblem, Gains, Options, SolverStatus};

/// One evaluated point of a search: certified or not, and the margin relative to
/// the check's threshold, `g = t* − |lmi_threshold|` (`g > 0` ≈ certified; NaN when
/// the solver did not finish: such a point counts as not certified and gives no estimate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pt {
    pub x: f64,
    pub ok: bool,
    pub g: f64,
}

/// Certifies `p` and returns the search point for parameter value `x`.
fn eval(x: f64, p: &CertifyProblem, o: &Options) -> Result<Pt, CertifyError> {
    eval_labelled("", x, p, o)
}

/// [`eval`] with a label for the trace line ([`Options::trace`]).
fn eval_labelled(label: &str, x: f64, p: &CertifyProblem, o: &Options) -> Result<Pt, CertifyError> {
    let c = certify(p, o)?;
    let g = match &c.check {
        Some(k) if c.status == SolverStatus::Solved && c.margin.is_finite() => c.margin + k.lmi_threshold,
        _ => f64::NAN,
    };
    if o.trace {
        eprintln!(
            "TRACE {label} x {x} ok {} g {g:e} t {:e} status {} {:.3}s",
            c.is_certified(),
            c.margin,
            c.status,
            c.wall_time
        );
    }
    Ok(Pt { x, ok: c.is_certified(), g })
}

/// One KKT thread per solve when solves run in parallel.
fn per_solve(o: &Options, threads: usize) -> Options {
    if threads > 1 {
        Options { solver_threads: 1, ..*o }
    } else {
        *o
    }
}

/// Evaluates `f` at every point on up to `threads` threads, order kept.
pub fn par_map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = threads.max(1).min(items.len().max(1));
    if threads == 1 {
        return items.iter().map(&f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let slots = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                slots.lock().expect("no panics while holding the lock")[i] = Some(r);
            });
        }
    });
    out.into_iter().map(|r| r.expect("every index was evaluated")).collect()
}

/// Threads to use: both cores of the target machine, or what is available.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(2)
}

/// How many points one search may evaluate at once: all `threads` when it runs alone,
/// or its share of them while `open` searches (its own included) run side by side —
/// one point each while there are more searches than threads, more once others finish.
#[derive(Clone, Copy)]
pub struct Lanes<'a> {
    pub threads: usize,
    pub open: Option<&'a AtomicUsize>,
}

impl<'a> Lanes<'a> {
    pub fn alone(threads: usize) -> Self {
        Lanes { threads: threads.max(1), open: None }
    }
    pub fn now(&self) -> usize {
        match self.open {
            None => self.threads,
            Some(n) => (self.threads / n.load(Ordering::Relaxed).max(1)).max(1),
        }
    }
}

/// Evaluates `xs` (on up to `xs.len()` threads) and returns them in order.
fn eval_all(xs: &[f64], at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync)) -> Result<Vec<Pt>, CertifyError> {
    par_map(xs, xs.len(), |&x| at(x)).into_iter().collect()
}

/// Walks from the certified point `a` through `steps` (in order, [`Lanes::now`]
/// per round) until a point is not certified: `Ok(Ok((path, b)))` with `path` the
/// certified points from `a` on (its last is the last certified) and `b` the first
/// failing point, or `Ok(Err(a))` if every step was certified (`a` = the last step).
pub fn expand(
    a: Pt,
    steps: &[f64],
    lanes: &Lanes,
    at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync),
) -> Result<Result<(Vec<Pt>, Pt), Pt>, CertifyError> {
    let mut path = vec![a];
    let mut rest = steps;
    while !rest.is_empty() {
        let (chunk, tail) = rest.split_at(lanes.now().min(rest.len()));
        rest = tail;
        for p in eval_all(chunk, at)? {
            if !p.ok {
                return Ok(Ok((path, p)));
            }
            path.push(p);
        }
    }
    Ok(Err(*path.last().unwrap()))
}

/// Where the margin `g` of the certified points reaches 0, from the points nearest the
/// boundary on which `g` falls monotonically towards it. Three points: the power law
/// `g = c·dᵖ` (`d` the distance to the crossing) through them, which covers how the margin
/// ends along `h` (`p ≈ ½`) and along a gain (`p ≈ 1…1.3`, docs §9); two points (or no
/// power law with a crossing below `limit`): a secant through `g^(1/p0)`. `None` without
/// two such points or when the estimate does not lie beyond the last point.
fn crossing(hist: &[Pt], dir: f64, p0: f64, limit: f64) -> Option<f64> {
    let a = *hist.last()?;
    let mut tail = vec![a]; // nearest first
    for p in hist.iter().rev().skip(1) {
        let last = tail.last().unwrap();
        if tail.len() == 3 || !(p.g.is_finite() && p.g > last.g) {
            break;
        }
        tail.push(*p);
    }
    if !(a.g.is_finite() && a.g > 0.0) || tail.len() < 2 {
        return None;
    }
    let beyond = |x: f64| (x.is_finite() && dir * (x - a.x) > 0.0).then_some(x);
    if tail.len() == 3 {
        if let Some(x) = power_law_crossing([tail[2], tail[1], tail[0]], dir, limit) {
            return Some(x);
        }
    }
    let (p, q) = (tail[1], tail[0]); // farther, nearer
    let (gp, gq) = (p.g.powf(1.0 / p0), q.g.powf(1.0 / p0));
    beyond(q.x + (q.x - p.x) * gq / (gp - gq))
}

/// Crossing `x_b` of `g = c·|x_b − x|ᵖ` through three points (farthest first, `g`
/// falling), searched between the nearest point and `limit`: the log-ratios
/// `ln(g1/g2)·ln(d2/d3) = ln(g2/g3)·ln(d1/d2)` fix `x_b` (bisection; the left side minus
/// the right falls from +∞ at the nearest point). `None` if no crossing below `limit`.
fn power_law_crossing(pts: [Pt; 3], dir: f64, limit: f64) -> Option<f64> {
    let s: Vec<f64> = pts.iter().map(|p| dir * p.x).collect();
    let (l12, l23) = ((pts[0].g / pts[1].g).ln(), (pts[1].g / pts[2].g).ln());
    let f = |sb: f64| {
        let d: Vec<f64> = s.iter().map(|&si| sb - si).collect();
        l12 * (d[1] / d[2]).ln() - l23 * (d[0] / d[1]).ln()
    };
    let (mut lo, mut hi) = (s[2], dir * limit);
    if !(hi > lo && f(hi) < 0.0) {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(dir * 0.5 * (lo + hi))
}

/// Boundary of the certified set between `a` (certified) and `b` (not; `b.x` may
/// lie on either side of `a.x`): returns `(lo, hi)` = (certified, not certified)
/// points with `|hi.x − lo.x| ≤ tol`. `before` are certified points met on the way to
/// `a` (in order), used by the estimate.
///
/// The margin is informative only on the certified side: there `t*` falls towards 0,
/// beyond the boundary it stays ≈ 0 (≈ −10⁻¹⁰, docs §9). Each round estimates the
/// crossing ([`crossing`]) and evaluates a window of width `0.8·tol` around it: with
/// two or more lanes both ends (a correct estimate ends the search in that round),
/// with one lane the end on the certified side (then, if the new estimate lies within
/// `tol`, the point `tol` beyond it, which ends the search if it fails). An estimate
/// that overshot (its point failed) is followed by one k-section round of the bracket,
/// as is a round without an estimate (one point per lane).
pub fn boundary(
    before: &[Pt],
    a: Pt,
    b: Pt,
    tol: f64,
    p0: f64,
    lanes: &Lanes,
    at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync),
) -> Result<(Pt, Pt), CertifyError> {
    let (mut a, mut b) = (a, b);
    let dir = (b.x - a.x).signum();
    let mut hist: Vec<Pt> = before.iter().copied().filter(|p| p.ok && dir * (a.x - p.x) > 0.0).collect();
    hist.push(a);
    let mut overshot = false;
    while (b.x - a.x).abs() > tol {
        let k = lanes.now();
        let len = (b.x - a.x).abs();
        let half = 0.4 * tol;
        // Distances from `a` (inside the open bracket) to evaluate this round.
        // An estimate at or beyond the failing end says nothing new: k-section instead.
        let est = if overshot { None } else { crossing(&hist, dir, p0, b.x).map(|x| dir * (x - a.x)) }
            .filter(|&d| d + half < len);
        let inside = |d: f64| d.clamp(0.02 * tol, len - 0.02 * tol);
        let mut ds: Vec<f64> = match est {
            Some(d) if k >= 2 && d - half > 0.1 * tol => vec![inside(d - half), inside(d + half)],
            Some(_) if k >= 2 => vec![inside(0.5 * tol), inside(0.98 * tol)],
            Some(d) if d - half > 0.1 * tol => vec![inside(d - half)],
            Some(_) => vec![inside(0.98 * tol)],
            None => (1..=k).map(|i| len * i as f64 / (k + 1) as f64).collect(),
        };
        ds.dedup_by(|x, y| (*x - *y).abs() < 1e-3 * tol);
        let xs: Vec<f64> = ds.iter().map(|d| a.x + dir * d).collect();
        let old_a = a.x;
        for p in eval_all(&xs, at)? {
            if p.ok {
                a = p;
                hist.push(p);
            } else {
                b = p;
                break;
            }
        }
        overshot = est.is_some() && a.x == old_a;
    }
    Ok((a, b))
}

/// Result of [`max_delay`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MaxDelay {
    /// Largest certified `h_d` found (s); `None` if no `h_d` tried was certified, the
    /// smallest tried (`first_failure`) being at most `resolution`.
    pub h_d: Option<f64>,
    /// Smallest failing `h_d` tried (s), `None` if `h_max` was certified.
    pub first_failure: Option<f64>,
    pub solves: usize,
}

/// Largest certified `h_d` to `resolution` s: bracket from the problem's `h_d`
/// (doubling, two points per round on two threads; if the first point fails, halving
/// towards 0 until a point is certified or one at most `resolution` has failed), then
/// [`boundary`]. So a certified delay below the first point is never skipped, and
/// `h_d: None` means every `h_d` tried failed, down to one `≤ resolution`.
pub fn max_delay(
    p: &CertifyProblem,
    o: &Options,
    resolution: f64,
    h_max: f64,
    threads: usize,
) -> Result<MaxDelay, CertifyError> {
    check_delay_search(p, resolution, h_max)?;
    max_delay_search(p, &per_solve(o, threads), resolution, h_max, None, &Lanes::alone(threads))
}

/// Finest resolution of [`max_delay`], s: the certified boundary is not sharper than the
/// solver's noise (≈ 10⁻³ s on the paper set), and a bracket much narrower than `h`'s
/// floating-point spacing could never close.
pub const MIN_DELAY_RESOLUTION: f64 = 1e-4;
/// Largest `h_max` of [`max_delay`], s: the LMI carries `h²`; the delays of an acoustic
/// link are seconds, and doubling up to it stays a handful of solves.
pub const MAX_DELAY_SEARCHED: f64 = 1000.0;

fn check_delay_search(p: &CertifyProblem, resolution: f64, h_max: f64) -> Result<(), CertifyError> {
    if !(resolution >= MIN_DELAY_RESOLUTION && h_max > resolution && h_max <= MAX_DELAY_SEARCHED) {
        return Err(CertifyError::BadSearch(format!(
            "need {MIN_DELAY_RESOLUTION} ≤ resolution ({resolution}) < h_max ({h_max}) ≤ {MAX_DELAY_SEARCHED}"
        )));
    }
    let mut q = p.clone();
    q.h_d = resolution;
    q.validate()
}

/// [`max_delay`] on `lanes`; `known` = the problem's own point if already solved.
fn max_delay_search(
    p: &CertifyProblem,
    o: &Options,
    resolution: f64,
    h_max: f64,
    known: Option<Pt>,
    lanes: &Lanes,
) -> Result<MaxDelay, CertifyError> {
    let count = AtomicUsize::new(0);
    let at = |h: f64| {
        count.fetch_add(1, Ordering::Relaxed);
        let mut q = p.clone();
        q.h_d = h;
        eval_labelled("h", h, &q, o)
    };
    let h0 = p.h_d.clamp(resolution, h_max);
    // Usually h0 is certified and 2·h0 is the bracket's other end: both in round 1.
    let mut ups = vec![h0];
    while *ups.last().unwrap() < h_max {
        ups.push((ups.last().unwrap() * 2.0).min(h_max));
    }
    let start = Pt { x: 0.0, ok: true, g: f64::NAN }; // h = 0: nothing evaluated yet
    let walked = match known.filter(|k| k.x == h0) {
        Some(k) if k.ok => expand(k, &ups[1..], lanes, &at)?.map(|(mut path, b)| {
            path.insert(0, start);
            (path, b)
        }),
        Some(k) => Ok((vec![start], k)),
        None => expand(start, &ups, lanes, &at)?,
    };
    let (path, b) = match walked {
        Err(top) => return Ok(MaxDelay { h_d: Some(top.x), first_failure: None, solves: count.into_inner() }),
        Ok((path, b)) if path.len() > 1 => (path, b),
        Ok((_, fail)) => {
            // h0 fails: halve towards 0 until a failing point is at most the resolution,
            // always below h0 (h0 may be the resolution itself; the certified delays
            // below it are what the search must not skip).
            let downs = halvings_below(fail.x, resolution);
            let mut b = fail;
            let mut found = None;
            let mut rest = &downs[..];
            'outer: while !rest.is_empty() {
                let (chunk, tail) = rest.split_at(lanes.now().min(rest.len()));
                rest = tail;
                for p in eval_all(chunk, &at)? {
                    if p.ok {
                        found = Some(p);
                        break 'outer;
                    }
                    b = p;
                }
            }
            match found {
                Some(a) => (vec![a], b),
                None => return Ok(MaxDelay { h_d: None, first_failure: Some(b.x), solves: count.into_inner() }),
            }
        }
    };
    // Along h the margin drops like a square root near the boundary (docs §9): p0 = 0.5.
    let (a, before) = path.split_last().expect("a certified point");
    let (lo, hi) = boundary(before, *a, b, resolution, 0.5, lanes, &at)?;
    Ok(MaxDelay { h_d: Some(lo.x), first_failure: Some(hi.x), solves: count.into_inner() })
}

/// `h/2, h/4, …` down to and including the first value `≤ resolution`.
fn halvings_below(h: f64, resolution: f64) -> Vec<f64> {
    let mut downs = vec![h / 2.0];
    while *downs.last().unwrap() > resolution {
        downs.push(downs.last().unwrap() / 2.0);
    }
    downs
}

/// Which gain a range is for.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GainName {
    Alpha,
    Beta,
    Gamma,
}

impl GainName {
    pub const ALL: [GainName; 3] = [GainName::Alpha, GainName::Beta, GainName::Gamma];
    pub fn get(self, g: Gains) -> f64 {
        match self {
            GainName::Alpha => g.alpha,
            GainName::Beta => g.beta,
            GainName::Gamma => g.gamma,
        }
    }
    pub fn set(self, mut g: Gains, v: f64) -> Gains {
        match self {
            GainName::Alpha => g.alpha = v,
            GainName::Beta => g.beta = v,
            GainName::Gamma => g.gamma = v,
        }
        g
    }
    pub fn symbol(self) -> &'static str {
        match self {
            GainName::Alpha => "alpha",
            GainName::Beta => "beta",
            GainName::Gamma => "gamma",
        }
    }
}

/// Certified interval of one gain with the other two fixed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GainRange {
    pub gain: GainName,
    pub nominal: f64,
    /// `None` when the nominal point itself is not certified.
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// `true` if the upper search hit `cap·nominal` still certified.
    pub upper_capped: bool,
    /// Solves of the lower and upper searches (the shared nominal solve not counted).
    pub solves: usize,
}

/// Certified intervals of α, β, γ around the nominal gains (relative
/// resolution `rel_tol`; upper search capped at `cap × nominal`): [`analyze`]
/// without the delay search.
pub fn ranges(
    p: &CertifyProblem,
    o: &Options,
    rel_tol: f64,
    cap: f64,
    threads: usize,
) -> Result<Vec<GainRange>, CertifyError> {
    Ok(analyze(p, o, &AnalyzeSpec { delay: None, rel_tol, cap }, threads)?.ranges)
}

/// What [`analyze`] searches.
#[derive(Clone, Copy, Debug)]
pub struct AnalyzeSpec {
    /// `(resolution, h_max)` of the max-delay search; `None`: ranges only.
    pub delay: Option<(f64, f64)>,
    /// Relative resolution of the gain intervals.
    pub rel_tol: f64,
    /// Upper gain searches stop (still certified) at `cap × nominal`.
    pub cap: f64,
}

/// Result of [`analyze`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Analysis {
    pub max_delay: Option<MaxDelay>,
    pub ranges: Vec<GainRange>,
}

/// Max-delay (if asked) and the certified gain intervals. The nominal point is solved
/// once and is also the delay search's first point; the delay search then runs on all
/// `threads` (two points per round), and the six one-sided gain searches (3 gains ×
/// lower/upper, each [`expand`] + [`boundary`]) as independent jobs, upper ends first,
/// one point at a time while more jobs than threads are open and more at once when the
/// last ones run ([`Lanes`]). (Running the delay search as a seventh job of the same
/// pool was measured no faster: the solves are the same, docs §11.)
pub fn analyze(p: &CertifyProblem, o: &Options, spec: &AnalyzeSpec, threads: usize) -> Result<Analysis, CertifyError> {
    let &AnalyzeSpec { delay, rel_tol, cap } = spec;
    p.validate()?;
    if !(rel_tol > 0.0 && cap > 1.0) {
        return Err(CertifyError::BadSearch(format!("need rel_tol ({rel_tol}) > 0 and cap ({cap}) > 1")));
    }
    if let Some((resolution, h_max)) = delay {
        check_delay_search(p, resolution, h_max)?;
    }
    let o1 = &per_solve(o, threads);
    let nominal = eval(0.0, p, o)?;
    let max_delay = match delay {
        Some((resolution, h_max)) => {
            // The nominal solve is the search's first point only if it is at h0
            // (not when h_d was clamped into [resolution, h_max]).
            let h0 = Pt { x: p.h_d, ..nominal };
            Some(max_delay_search(p, o1, resolution, h_max, Some(h0), &Lanes::alone(threads))?)
        }
        None => None,
    };
    let unknown = |gn: GainName| GainRange {
        gain: gn,
        nominal: gn.get(p.gains),
        lower: None,
        upper: None,
        upper_capped: false,
        solves: 0,
    };
    if !nominal.ok {
        return Ok(Analysis { max_delay, ranges: GainName::ALL.iter().map(|&gn| unknown(gn)).collect() });
    }
    let jobs: Vec<(GainName, bool)> = [true, false].iter().flat_map(|&up| GainName::ALL.map(|g| (g, up))).collect();
    let open = AtomicUsize::new(jobs.len());
    let lanes = Lanes { threads: threads.max(1), open: Some(&open) };
    let ends = par_map(&jobs, threads, |&(gn, upper)| {
        let r = gain_search(p, o1, nominal, gn, upper, rel_tol, cap, &lanes);
        open.fetch_sub(1, Ordering::Relaxed);
        r
    });
    let mut ranges: Vec<GainRange> = GainName::ALL.iter().map(|&gn| unknown(gn)).collect();
    for (&(gn, upper), end) in jobs.iter().zip(ends) {
        let (v, capped, n) = end?;
        let r = &mut ranges[GainName::ALL.iter().position(|&g| g == gn).expect("one of ALL")];
        if upper {
            (r.upper, r.upper_capped) = (Some(v), capped);
        } else {
            r.lower = Some(v);
        }
        r.solves += n;
    }
    Ok(Analysis { max_delay, ranges })
}

/// One end of a gain's certified interval from the certified nominal point: returns
/// (bound, capped, solves).
#[allow(clippy::too_many_arguments)]
fn gain_search(
    p: &CertifyProblem,
    o: &Options,
    nominal: Pt,
    gn: GainName,
    upper: bool,
    rel_tol: f64,
    cap: f64,
    lanes: &Lanes,
) -> Result<(f64, bool, usize), CertifyError> {
    let nom = gn.get(p.gains);
    let count = AtomicUsize::new(0);
    let label = format!("{}{}", gn.symbol(), if upper { "+" } else { "-" });
    let at = |v: f64| {
        count.fetch_add(1, Ordering::Relaxed);
        let mut q = p.clone();
        q.gains = gn.set(p.gains, v);
        eval_labelled(&label, v, &q, o)
    };
    let tol = (rel_tol * nom).max(1e-6);
    let a = Pt { x: nom, ..nominal };
    let bracket = if upper {
        let mut steps = vec![];
        let mut v = nom;
        while v < cap * nom {
            v = (v * 2.0).min(cap * nom);
            steps.push(v);
        }
        expand(a, &steps, lanes, &at)?
    } else {
        // The certified set is [l, …] with l ≥ 0; 0 first (γ = 0 is usually certified).
        expand(a, &[0.0], lanes, &at)?
    };
    let (v, capped) = match bracket {
        Err(end) => (end.x, upper),
        // Along a gain the margin decays about linearly (docs §9): p0 = 1.
        Ok((path, b)) => {
            let (a, before) = path.split_last().expect("a certified point");
            (boundary(before, *a, b, tol, 1.0, lanes, &at)?.0.x, false)
        }
    };
    Ok((v, capped, count.into_inner()))
}

/// One point of the (α, β) map.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RegionPoint {
    pub alpha: f64,
    pub beta: f64,
    pub certified: bool,
    pub margin: f64,
}

/// Certifies every `(α, β)` of an `na × nb` grid at fixed γ.
pub fn region(
    p: &CertifyProblem,
    o: &Options,
    alpha: (f64, f64, usize),
    beta: (f64, f64, usize),
    threads: usize,
) -> Result<Vec<RegionPoint>, CertifyError> {
    let o = &per_solve(o, threads);
    p.validate()?;
    let lin = |(a, b, n): (f64, f64, usize), i: usize| if n <= 1 { a } else { a + (b - a) * i as f64 / (n - 1) as f64 };
    let pts: Vec<(f64, f64)> = (0..alpha.2)
        .flat_map(|i| (0..beta.2).map(move |j| (i, j)))
        .map(|(i, j)| (lin(alpha, i), lin(beta, j)))
        .collect();
    let res = par_map(&pts, threads, |&(a, b)| {
        let mut q = p.clone();
        q.gains.alpha = a;
        q.gains.beta = b;
        certify(&q, o).map(|c| RegionPoint { alpha: a, beta: b, certified: c.is_certified(), margin: c.margin })
    });
    res.into_iter().collect()
}

/// CSV text of a region map (`alpha,beta,certified,margin`).
pub fn region_csv(points: &[RegionPoint]) -> String {
    let mut s = String::from("alpha,beta,certified,margin\n");
    for p in points {
        s.push_str(&format!("{},{},{},{:e}\n", p.alpha, p.beta, p.certified as u8, p.margin));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic margin: `g = c·(x_b − x)ᵖ` on the certified side (direction `dir`), a
    /// saturated `−10⁻⁸` beyond, like `t*` of the LMI (docs §9).
    fn synthetic(xb: f64, dir: f64, c: f64, p: f64) -> impl Fn(f64) -> Result<Pt, CertifyError> + Sync {
        move |x: f64| {
            let d = dir * (xb - x);
            Ok(if d > 0.0 { Pt { x, ok: true, g: c * d.powf(p) } } else { Pt { x, ok: false, g: -1e-8 } })
        }
    }

    #[test]
    fn power_law_crossing_is_exact_for_a_power_law() {
        for (dir, p) in [(1.0, 0.5), (1.0, 1.0), (1.0, 1.3), (-1.0, 0.7), (-1.0, 2.0)] {
            let f = synthetic(2.0, dir, 3e-6, p);
            let pts = [0.5, 1.0, 1.5].map(|s| f(2.0 - dir * (2.0 - s)).unwrap());
            let xb = power_law_crossing(pts, dir, 2.0 + dir * 10.0).expect("a crossing");
            assert!((xb - 2.0).abs() < 1e-9, "dir {dir} p {p}: {xb}");
        }
        // Exponential decay has no finite crossing: no estimate.
        let pts = [0.0, 1.0, 2.0].map(|x: f64| Pt { x, ok: true, g: (-x).exp() });
        assert_eq!(power_law_crossing(pts, 1.0, 100.0), None);
    }

    #[test]
    fn boundary_brackets_within_tolerance_in_few_solves() {
        // From two certified points and a far failure: every returned pair is a certified
        // and a failing point within `tol` of each other around the true crossing, in at
        // most 6 evaluations with one lane (the bisection alone needs ⌈log2(len/tol)⌉ = 9).
        for (dir, p) in [(1.0, 0.5), (1.0, 1.0), (1.0, 1.3), (-1.0, 1.0), (-1.0, 0.5)] {
            let xb = 1.0;
            let f = synthetic(xb, dir, 1e-6, p);
            let count = AtomicUsize::new(0);
            let at = |x: f64| {
                count.fetch_add(1, Ordering::Relaxed);
                f(x)
            };
            let (p1, p2) = (f(xb - dir * 0.6).unwrap(), f(xb - dir * 0.4).unwrap());
            let fail = f(xb + dir * 0.3).unwrap();
            let tol = 0.0015;
            for lanes in [1, 2] {
                count.store(0, Ordering::Relaxed);
                let (lo, hi) = boundary(&[p1], p2, fail, tol, 1.0, &Lanes::alone(lanes), &at).unwrap();
                let n = count.load(Ordering::Relaxed);
                assert!(lo.ok && !hi.ok && (hi.x - lo.x).abs() <= tol, "dir {dir} p {p}: {lo:?} {hi:?}");
                assert!(dir * (xb - lo.x) > 0.0 && dir * (hi.x - xb) >= 0.0);
                assert!(n <= 6, "dir {dir} p {p} lanes {lanes}: {n} evaluations");
            }
        }
    }

    #[test]
    fn halvings_go_below_the_first_point_and_reach_the_resolution() {
        // The first point may be the resolution itself (`--resolution 1` raises it there).
        assert_eq!(halvings_below(1.0, 1.0), vec![0.5]);
        assert_eq!(halvings_below(0.8, 0.2), vec![0.4, 0.2]);
        assert_eq!(halvings_below(0.8, 0.15), vec![0.4, 0.2, 0.1]);
    }

    #[test]
    fn boundary_without_an_estimate_bisects() {
        // A margin that says nothing (constant): still a valid bracket, by k-section.
        let at = |x: f64| Ok(if x < 0.37 { Pt { x, ok: true, g: 1.0 } } else { Pt { x, ok: false, g: -1.0 } });
        let (lo, hi) = boundary(&[], at(0.0).unwrap(), at(1.0).unwrap(), 1e-3, 1.0, &Lanes::alone(2), &at).unwrap();
        assert!(lo.ok && !hi.ok && hi.x - lo.x <= 1e-3 && lo.x < 0.37 && hi.x >= 0.37);
    }
}
