//! Sweeps over the certificate (docs §9): largest certified `h_d`, certified
//! gain intervals, and the (α, β) region map. Parallel with `std::thread::scope`.
//!
//! Each search assumes the certified set along the searched line is an
//! interval containing the starting point (it is for the default sets as the
//! region map shows; it is not a theorem). Every returned bound is itself a
//! certified point and the returned first failure lies within the resolution of
//! it: the search keeps a bracket `(a certified, b not certified)` and only
//! stops when `|b − a| ≤ tol`. Points are placed by regula falsi on the margin
//! (one helper, [`boundary`], for every search), never trusted: the verdicts decide.

use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::{certify, CertifyError, CertifyProblem, Gains, Options, SolverStatus};

/// One evaluated point of a search: certified or not, and the margin relative to
/// the check's threshold, `g = t* − |lmi_threshold|` (`g > 0` ≈ certified; NaN when
/// the solver did not finish, then the search bisects).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pt {
    pub x: f64,
    pub ok: bool,
    pub g: f64,
}

/// Certifies `p` and returns the search point for parameter value `x`.
fn eval(x: f64, p: &CertifyProblem, o: &Options) -> Result<Pt, CertifyError> {
    let c = certify(p, o)?;
    let g = match &c.check {
        Some(k) if c.status == SolverStatus::Solved && c.margin.is_finite() => c.margin + k.lmi_threshold,
        _ => f64::NAN,
    };
    if std::env::var_os("SWEEP_TRACE").is_some() {
        eprintln!(
            "TRACE x {x} ok {} g {g:e} t {:e} status {} {:.3}s",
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

/// Evaluates `xs` (up to `threads` at once) and returns them in order.
fn eval_all(
    xs: &[f64],
    threads: usize,
    at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync),
) -> Result<Vec<Pt>, CertifyError> {
    par_map(xs, threads, |&x| at(x)).into_iter().collect()
}

/// Walks from the certified point `a` through `steps` (in order, up to `threads`
/// per round) until a point is not certified: `Ok(Ok((a, b)))` with `a` the last
/// certified and `b` the first failing point, or `Ok(Err(a))` if every step was
/// certified (`a` = the last step).
pub fn expand(
    mut a: Pt,
    steps: &[f64],
    threads: usize,
    at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync),
) -> Result<Result<(Pt, Pt), Pt>, CertifyError> {
    for chunk in steps.chunks(threads.max(1)) {
        for p in eval_all(chunk, threads, at)? {
            if !p.ok {
                return Ok(Ok((a, p)));
            }
            a = p;
        }
    }
    Ok(Err(a))
}

/// Boundary of the certified set between `a` (certified) and `b` (not; `b.x` may
/// lie on either side of `a.x`): returns `(lo, hi)` = (certified, not certified)
/// points with `|hi.x − lo.x| ≤ tol`.
///
/// The margin is informative only on the certified side: there `t*` falls towards 0,
/// beyond the boundary it stays ≈ 0 (≈ −10⁻¹⁰, docs §9). Along a gain it decays
/// convexly (a straight line through two points undershoots the crossing a little),
/// along `h` it drops steeply near the boundary, like a square root of the distance (a
/// straight line overshoots, one through `g²` fits). So each round extrapolates the
/// crossing `g = 0` by a straight line through `g^(1/p)` of the last two certified points,
/// `p` adapted from the misses (start `p0`; overshoot: × 0.6; undershoot: × 1.3, ≤ 2),
/// (at least `2·tol` apart) and evaluates a window of width `0.9·tol` around the
/// estimate — both ends with two threads, the end on the certified side with one
/// (the other end next round). A correct estimate ends the search in that round.
/// Without an estimate, or when the previous estimate missed and produced no new
/// certified point, the round k-sects the bracket instead (one point per thread).
pub fn boundary(
    a: Pt,
    b: Pt,
    tol: f64,
    p0: f64,
    threads: usize,
    at: &(impl Fn(f64) -> Result<Pt, CertifyError> + Sync),
) -> Result<(Pt, Pt), CertifyError> {
    let (mut a, mut b) = (a, b);
    let dir = (b.x - a.x).signum();
    let k = threads.max(1);
    let mut prev: Option<Pt> = None; // the certified point before `a`
    let mut missed = false;
    // Model g ∝ (distance to the crossing)^p: extrapolate g^(1/p) linearly. p starts at
    // p0 and adapts: × 0.6 after an overshoot, × 1.3 (≤ 2) after an undershoot.
    let mut p_exp: f64 = p0;
    let mut overshoots = 0;
    while (b.x - a.x).abs() > tol {
        let len = (b.x - a.x).abs();
        let w = 0.9 * tol;
        // Straight-line extrapolation of g (or g²) from (prev, a) to 0, as distance from a.
        let est = prev.filter(|_| !missed).and_then(|p0| {
            let d = (a.x - p0.x).abs();
            let (g0, g1) = (p0.g.max(0.0).powf(1.0 / p_exp), a.g.max(0.0).powf(1.0 / p_exp));
            (d >= 2.0 * tol && g0.is_finite() && g1.is_finite() && p0.g > a.g && a.g > 0.0)
                .then(|| (d * g1 / (g0 - g1)).min(len))
        });
        let pts: Vec<f64> = match est {
            Some(s) => {
                let lo = (s - 0.5 * w).clamp(0.0, (len - w).max(0.0));
                let hi = (lo + w).min(len);
                let mut v: Vec<f64> = [lo, hi].into_iter().filter(|&d| d > 0.05 * tol && d < len).collect();
                v.truncate(k);
                if v.is_empty() {
                    v.push(0.5 * len);
                }
                v
            }
            None => (1..=k).map(|i| len * i as f64 / (k + 1) as f64).collect(),
        };
        let xs: Vec<f64> = pts.iter().map(|d| a.x + dir * d).collect();
        let (old_a, old_b_x) = (a, b.x);
        for p in eval_all(&xs, threads, at)? {
            if p.ok {
                a = p;
            } else {
                b = p;
                break;
            }
        }
        if a != old_a {
            prev = Some(old_a);
        }
        // An estimate that produced no certified point overshot; one whose points were all
        // certified undershot. Two overshoots in a row are followed by one k-section round.
        if est.is_some() {
            if a == old_a {
                p_exp *= 0.6;
                overshoots += 1;
            } else {
                if b.x == old_b_x {
                    p_exp = (p_exp * 1.3).min(2.0);
                }
                overshoots = 0;
            }
        }
        missed = overshoots >= 2;
        if missed {
            overshoots = 0;
        }
    }
    Ok((a, b))
}

/// Result of [`max_delay`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MaxDelay {
    /// Largest certified `h_d` found (s), `None` if not even `resolution` is.
    pub h_d: Option<f64>,
    /// Smallest failing `h_d` tried (s), `None` if `h_max` was certified.
    pub first_failure: Option<f64>,
    pub solves: usize,
}

/// Largest certified `h_d` to `resolution` s: bracket from the problem's `h_d`
/// (doubling or halving, two points per round on two threads), then [`boundary`].
pub fn max_delay(
    p: &CertifyProblem,
    o: &Options,
    resolution: f64,
    h_max: f64,
    threads: usize,
) -> Result<MaxDelay, CertifyError> {
    let o = &per_solve(o, threads);
    if !(resolution > 0.0 && h_max > resolution) {
        return Err(CertifyError::BadSearch(format!("need 0 < resolution ({resolution}) < h_max ({h_max})")));
    }
    let mut q = p.clone();
    q.h_d = resolution;
    q.validate()?;
    let count = AtomicUsize::new(0);
    let at = |h: f64| {
        count.fetch_add(1, Ordering::Relaxed);
        let mut q = p.clone();
        q.h_d = h;
        eval(h, &q, o)
    };
    let h0 = p.h_d.clamp(resolution, h_max);
    // Round 1: h0 and 2·h0 at once (the second is usually the bracket's other end).
    let mut ups = vec![h0];
    while *ups.last().unwrap() < h_max {
        ups.push((ups.last().unwrap() * 2.0).min(h_max));
    }
    let start = Pt { x: 0.0, ok: true, g: f64::NAN }; // h = 0: nothing evaluated yet
    let (a, b) = match expand(start, &ups, threads, &at)? {
        Err(top) => return Ok(MaxDelay { h_d: Some(top.x), first_failure: None, solves: count.into_inner() }),
        Ok((a, b)) if a.x > 0.0 => (a, b),
        Ok((_, fail)) => {
            // h0 fails: halve down to the resolution.
            let mut downs = Vec::new();
            let mut h = fail.x / 2.0;
            while h > resolution {
                downs.push(h);
                h /= 2.0;
            }
            downs.push(resolution);
            let mut b = fail;
            let mut found = None;
            'outer: for chunk in downs.chunks(threads.max(1)) {
                for p in eval_all(chunk, threads, &at)? {
                    if p.ok {
                        found = Some(p);
                        break 'outer;
                    }
                    b = p;
                }
            }
            match found {
                Some(a) => (a, b),
                None => return Ok(MaxDelay { h_d: None, first_failure: Some(b.x), solves: count.into_inner() }),
            }
        }
    };
    // Along h the margin drops like a square root near the boundary (docs §9): p0 = 0.5.
    let (lo, hi) = boundary(a, b, resolution, 0.5, threads, &at)?;
    Ok(MaxDelay { h_d: Some(lo.x), first_failure: Some(hi.x), solves: count.into_inner() })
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
/// resolution `rel_tol`; upper search capped at `cap × nominal`). The nominal
/// point is solved once; then the six one-sided searches (3 gains × lower/upper)
/// run as independent jobs on `threads` threads, each with [`expand`] and
/// [`boundary`] on one thread.
pub fn ranges(
    p: &CertifyProblem,
    o: &Options,
    rel_tol: f64,
    cap: f64,
    threads: usize,
) -> Result<Vec<GainRange>, CertifyError> {
    let o1 = &per_solve(o, threads);
    p.validate()?;
    if !(rel_tol > 0.0 && cap > 1.0) {
        return Err(CertifyError::BadSearch(format!("need rel_tol ({rel_tol}) > 0 and cap ({cap}) > 1")));
    }
    let nominal = eval(0.0, p, o)?;
    if !nominal.ok {
        return Ok(GainName::ALL
            .iter()
            .map(|&gn| GainRange {
                gain: gn,
                nominal: gn.get(p.gains),
                lower: None,
                upper: None,
                upper_capped: false,
                solves: 0,
            })
            .collect());
    }
    let jobs: Vec<(GainName, bool)> = GainName::ALL.iter().flat_map(|&g| [(g, false), (g, true)]).collect();
    let results = par_map(&jobs, threads, |&(gn, upper)| -> Result<(f64, bool, usize), CertifyError> {
        let nom = gn.get(p.gains);
        let count = AtomicUsize::new(0);
        let at = |v: f64| {
            count.fetch_add(1, Ordering::Relaxed);
            let mut q = p.clone();
            q.gains = gn.set(p.gains, v);
            eval(v, &q, o1)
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
            expand(a, &steps, 1, &at)?
        } else {
            // The certified set is [l, …] with l ≥ 0; 0 first (γ = 0 is usually certified).
            expand(a, &[0.0], 1, &at)?
        };
        let (v, capped) = match bracket {
            Err(end) => (end.x, upper),
            // Along a gain the margin decays about linearly (docs §9): p0 = 1.
            Ok((a, b)) => (boundary(a, b, tol, 1.0, 1, &at)?.0.x, false),
        };
        Ok((v, capped, count.into_inner()))
    });
    let mut out = Vec::new();
    for (i, gn) in GainName::ALL.iter().enumerate() {
        let (lo, _, n_lo) = results[2 * i].clone()?;
        let (up, capped, n_up) = results[2 * i + 1].clone()?;
        out.push(GainRange {
            gain: *gn,
            nominal: gn.get(p.gains),
            lower: Some(lo),
            upper: Some(up),
            upper_capped: capped,
            solves: n_lo + n_up,
        });
    }
    Ok(out)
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
