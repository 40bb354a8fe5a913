//! Sweeps over the certificate (docs §9): largest certified `h_d`, certified
//! gain intervals, and the (α, β) region map. Parallel with `std::thread::scope`.
//!
//! Each search assumes the certified set along the searched line is an
//! interval containing the starting point (it is for the default sets as the
//! region map shows; it is not a theorem). Every returned bound is itself a
//! certified point: bisection keeps `lo` certified and `hi` not.

use serde::{Deserialize, Serialize};

use crate::{certify, CertifyError, CertifyProblem, Gains, Options};

/// Certified or not at one point.
fn ok(p: &CertifyProblem, o: &Options) -> Result<bool, CertifyError> {
    Ok(certify(p, o)?.is_certified())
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
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let slots = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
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

/// k-section search on `[lo, hi]` with `lo` certified, `hi` not, until
/// `hi − lo ≤ tol`; `threads` interior points per round.
fn ksection(
    mut lo: f64,
    mut hi: f64,
    tol: f64,
    threads: usize,
    at: &(impl Fn(f64) -> Result<bool, CertifyError> + Sync),
) -> Result<(f64, f64), CertifyError> {
    let k = threads.max(1);
    while hi - lo > tol {
        let pts: Vec<f64> = (1..=k).map(|i| lo + (hi - lo) * i as f64 / (k + 1) as f64).collect();
        let res = par_map(&pts, k, |&x| at(x));
        let mut new_lo = lo;
        let mut new_hi = hi;
        for (x, r) in pts.iter().zip(res) {
            if r? {
                new_lo = *x;
            } else {
                new_hi = *x;
                break;
            }
        }
        lo = new_lo;
        hi = new_hi;
    }
    Ok((lo, hi))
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

/// Largest certified `h_d` to `resolution` s: doubling/halving bracket from
/// the problem's `h_d`, then k-section with one point per thread (docs §9).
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
    let count = std::sync::atomic::AtomicUsize::new(0);
    let at = |h: f64| {
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut q = p.clone();
        q.h_d = h;
        ok(&q, o)
    };
    // Bracket around the problem's own h_d (usually close), then k-section.
    let h0 = p.h_d.clamp(resolution, h_max);
    let (lo, hi);
    if at(h0)? {
        let mut l = h0;
        let mut h = (h0 * 2.0).min(h_max);
        while h > l {
            if !at(h)? {
                break;
            }
            l = h;
            h = (h * 2.0).min(h_max);
        }
        if l >= h_max {
            return Ok(MaxDelay { h_d: Some(l), first_failure: None, solves: count.into_inner() });
        }
        (lo, hi) = (l, h);
    } else {
        let mut h = h0;
        let mut l = h0 / 2.0;
        loop {
            if l < resolution {
                if h > resolution && at(resolution)? {
                    l = resolution;
                    break;
                }
                return Ok(MaxDelay { h_d: None, first_failure: Some(resolution.min(h)), solves: count.into_inner() });
            }
            if at(l)? {
                break;
            }
            h = l;
            l /= 2.0;
        }
        (lo, hi) = (l, h);
    }
    let (lo, hi) = ksection(lo, hi, resolution, threads, &at)?;
    Ok(MaxDelay { h_d: Some(lo), first_failure: Some(hi), solves: count.into_inner() })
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
}

/// Certified intervals of α, β, γ around the nominal gains (relative
/// resolution `rel_tol`; upper search capped at `cap × nominal`).
pub fn ranges(
    p: &CertifyProblem,
    o: &Options,
    rel_tol: f64,
    cap: f64,
    threads: usize,
) -> Result<Vec<GainRange>, CertifyError> {
    let o = &per_solve(o, threads);
    p.validate()?;
    if !(rel_tol > 0.0 && cap > 1.0) {
        return Err(CertifyError::BadSearch(format!("need rel_tol ({rel_tol}) > 0 and cap ({cap}) > 1")));
    }
    let nominal_ok = ok(p, o)?;
    // Six independent searches (3 gains × lower/upper) shared over the threads.
    let jobs: Vec<(GainName, bool)> = GainName::ALL.iter().flat_map(|&g| [(g, false), (g, true)]).collect();
    let results =
        par_map(&jobs, if nominal_ok { threads } else { 1 }, |&(gn, upper)| -> Result<(f64, bool), CertifyError> {
            let nom = gn.get(p.gains);
            let at = |v: f64| {
                let mut q = p.clone();
                q.gains = gn.set(p.gains, v);
                ok(&q, o)
            };
            let tol = (rel_tol * nom).max(1e-6);
            if !nominal_ok {
                return Ok((f64::NAN, false));
            }
            if upper {
                let mut lo = nom;
                let mut hi = nom * 2.0;
                while at(hi)? {
                    lo = hi;
                    if hi >= cap * nom {
                        return Ok((hi, true));
                    }
                    hi *= 2.0;
                }
                Ok((ksection(lo, hi, tol, 1, &at)?.0, false))
            } else {
                if at(0.0)? {
                    return Ok((0.0, false));
                }
                // lower bound: the certified set is [l, …] with l > 0; bisect on (0, nom].
                let (_, hi) = ksection_down(0.0, nom, tol, &at)?;
                Ok((hi, false))
            }
        });
    let mut out = Vec::new();
    for (i, gn) in GainName::ALL.iter().enumerate() {
        let (lo, _) = results[2 * i].clone()?;
        let (up, capped) = results[2 * i + 1].clone()?;
        out.push(GainRange {
            gain: *gn,
            nominal: gn.get(p.gains),
            lower: nominal_ok.then_some(lo),
            upper: nominal_ok.then_some(up),
            upper_capped: capped,
        });
    }
    Ok(out)
}

/// Bisection for a lower bound: `lo` not certified, `hi` certified.
fn ksection_down(
    mut lo: f64,
    mut hi: f64,
    tol: f64,
    at: &impl Fn(f64) -> Result<bool, CertifyError>,
) -> Result<(f64, f64), CertifyError> {
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        if at(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi))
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
