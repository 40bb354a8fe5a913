//! The campaign figures: convergence time (histogram and empirical CDF), worst-case
//! formation error over seeds, and the certified (α, β) region with the simulated outcome
//! of every grid point. Each is written as PNG and SVG, like the run figures.

use super::campaign::{group_by, Group, Outcome, Results, SEED_KEY};
use super::{err, range, COLOURS};
use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const ALPHA_KEY: &str = "gains.alpha";
const BETA_KEY: &str = "gains.beta";

/// Errors are drawn on a log axis; smaller ones sit on this floor (m), as in the run's
/// formation-error figure.
const ERROR_FLOOR_M: f64 = 1e-3;

fn outcome_colour(outcome: Outcome) -> RGBColor {
    match outcome {
        Outcome::Converged => COLOURS[3],
        Outcome::Bounded => COLOURS[5],
        Outcome::Diverged => COLOURS[1],
    }
}

/// "converged 12, bounded 3, diverged 3 of 18 runs".
fn counts(results: &Results) -> String {
    let parts: Vec<String> = Outcome::ALL.iter().map(|&o| format!("{} {}", o.name(), results.count(o))).collect();
    format!("{} of {} runs", parts.join(", "), results.runs.len())
}

/// Draws every campaign figure into `out`; returns the names written (without extension).
pub fn draw_all(results: &Results, out: &Path) -> Result<Vec<String>> {
    let mut made = Vec::new();
    made.push(both!(out, "campaign_convergence", (1400, 620), |root| draw_convergence(&root, results)));
    made.push(both!(out, "campaign_errors", (1200, 720), |root| draw_errors(&root, results)));
    match (results.key_index(ALPHA_KEY), results.key_index(BETA_KEY)) {
        (Some(a), Some(b)) => {
            made.push(both!(out, "campaign_region", (1300, 900), |root| draw_region(&root, results, a, b)))
        }
        _ => eprintln!(
            "note: no campaign_region figure: the campaign does not vary both `{ALPHA_KEY}` and `{BETA_KEY}` \
             (it varies {})",
            if results.keys.is_empty() { "nothing".to_string() } else { results.keys.join(", ") }
        ),
    }
    Ok(made)
}

/// Histogram bins of `values` (sorted): square-root rule, at most 40 bins.
fn histogram(values: &[f64]) -> (f64, f64, Vec<u32>) {
    let (mut lo, mut hi) = (values[0], values[values.len() - 1]);
    if hi - lo < 1e-9 * lo.abs().max(1.0) {
        let half = 0.05 * lo.abs().max(1.0);
        (lo, hi) = (lo - half, hi + half);
    }
    let bins = ((values.len() as f64).sqrt().ceil() as usize).clamp(1, 40);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in values {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    (lo, width, counts)
}

/// A histogram panel of `values` (sorted, not empty), with `mark` drawn as a labelled
/// vertical line.
fn draw_histogram<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    x_desc: &str,
    values: &[f64],
    mark: Option<(f64, String)>,
) -> Result<()> {
    let (lo, width, bins) = histogram(values);
    let hi = lo + width * bins.len() as f64;
    let top = bins.iter().copied().max().unwrap_or(1) + 1;
    let pad = 0.02 * (hi - lo);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(lo - pad..hi + pad, 0u32..top)
        .map_err(err)?;
    chart.configure_mesh().x_desc(x_desc).y_desc("runs").label_style(("sans-serif", 14)).draw().map_err(err)?;
    let fill = COLOURS[2].mix(0.55).filled();
    let edge = ShapeStyle::from(&COLOURS[2]).stroke_width(1);
    for (k, &n) in bins.iter().enumerate().filter(|&(_, &n)| n > 0) {
        let (x0, x1) = (lo + width * k as f64, lo + width * (k + 1) as f64);
        chart.draw_series(std::iter::once(Rectangle::new([(x0, 0), (x1, n)], fill))).map_err(err)?;
        chart.draw_series(std::iter::once(Rectangle::new([(x0, 0), (x1, n)], edge))).map_err(err)?;
    }
    if let Some((x, text)) = mark {
        let style = ShapeStyle::from(&COLOURS[1]).stroke_width(2);
        chart
            .draw_series(LineSeries::new(vec![(x, 0), (x, top)], style))
            .map_err(err)?
            .label(text)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
        super::legend(&mut chart, 14)?;
    }
    Ok(())
}

/// An empty panel saying why it is empty.
fn draw_empty<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, caption: &str, why: &str) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(err)?;
    chart.configure_mesh().disable_mesh().disable_x_axis().disable_y_axis().draw().map_err(err)?;
    chart.draw_series(std::iter::once(Text::new(why.to_string(), (0.3, 0.5), ("sans-serif", 20.0)))).map_err(err)?;
    Ok(())
}

fn draw_convergence<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, results: &Results) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(44);
    top.titled(&format!("Convergence time, campaign {} — {}", results.name, counts(results)), ("sans-serif", 22))
        .map_err(err)?;
    let (left, right) = body.split_horizontally(700);
    let mut times: Vec<f64> = results.runs.iter().filter_map(|r| r.convergence_time_s).collect();
    times.sort_by(f64::total_cmp);
    if times.is_empty() {
        draw_empty(&left, "histogram", "no converged run")?;
        draw_empty(&right, "empirical CDF", "no converged run")?;
        root.present().map_err(err)?;
        return Ok(());
    }
    let n = times.len();
    draw_histogram(&left, &format!("histogram over the {n} converged runs"), "convergence time (s)", &times, None)?;

    let (t0, t1) = range(times.iter().copied());
    let mut chart = ChartBuilder::on(&right)
        .caption("empirical CDF over the converged runs", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, 0.0..1.05)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("convergence time (s)")
        .y_desc("fraction converged by then")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let mut steps = vec![(t0, 0.0)];
    for (k, &t) in times.iter().enumerate() {
        steps.push((t, k as f64 / n as f64));
        steps.push((t, (k + 1) as f64 / n as f64));
    }
    steps.push((t1, 1.0));
    chart.draw_series(LineSeries::new(steps, ShapeStyle::from(&COLOURS[2]).stroke_width(2))).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The worst steady-state error of a group of seeds, or `None` when a seed diverged
/// (or no run has a steady state).
fn worst_error(group: &Group) -> Option<f64> {
    if group.worst_outcome() == Outcome::Diverged {
        return None;
    }
    group.runs.iter().filter_map(|r| r.steady_state_error_m).filter(|e| e.is_finite()).reduce(f64::max)
}

/// The data and axes of [`draw_errors`]: each point's worst error, the log error axis,
/// the x axis (the one numeric varied key, or the points in order) and its labels.
struct ErrorAxes {
    worst: Vec<Option<f64>>,
    e0: f64,
    e1: f64,
    caption: String,
    numeric: bool,
    x: Vec<f64>,
    x0: f64,
    x1: f64,
    x_desc: String,
    labels: Vec<String>,
}

impl ErrorAxes {
    fn of(results: &Results, point_keys: &[usize], groups: &[Group], seeds: &str) -> Self {
        let names: Vec<&str> = point_keys.iter().map(|&i| results.keys[i].as_str()).collect();
        let worst: Vec<Option<f64>> = groups.iter().map(worst_error).collect();
        let diverged = groups.iter().filter(|g| g.worst_outcome() == Outcome::Diverged).count();
        let drawn = || worst.iter().flatten().map(|e| e.max(ERROR_FLOOR_M));
        let (lo, hi) = (drawn().fold(f64::INFINITY, f64::min), drawn().fold(0.0, f64::max));
        // Padded by factors (a log axis); room at the top for the crosses of diverged points.
        let headroom = if diverged > 0 { 2.0 } else { 1.25 };
        let (e0, e1) = if lo.is_finite() { (lo / 1.25, hi * headroom) } else { (ERROR_FLOOR_M, 1.0) };
        let (e0, e1) = (e0.max(ERROR_FLOOR_M), e1.max(e0 * 2.0));
        let caption = format!(
            "Worst steady-state formation error over the {seeds} of each point, campaign {} ({} points, {diverged} with a \
             diverged run)",
            results.name,
            groups.len()
        );
        // One numeric varied key: its values on the x axis; otherwise the points in order.
        let numeric: Option<Vec<f64>> =
            if names.len() == 1 { groups.iter().map(|g| g.values[0].number()).collect() } else { None };
        let x: Vec<f64> = numeric.clone().unwrap_or_else(|| (0..groups.len()).map(|k| k as f64).collect());
        let (x0, x1) = if numeric.is_some() { range(x.iter().copied()) } else { (-0.5, groups.len() as f64 - 0.5) };
        let x_desc = if numeric.is_some() {
            names[0].to_string()
        } else {
            format!("parameter point, in ascending order of ({})", names.join(", "))
        };
        let labels: Vec<String> =
            groups.iter().map(|g| g.values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(", ")).collect();
        ErrorAxes { worst, e0, e1, caption, numeric: numeric.is_some(), x, x0, x1, x_desc, labels }
    }
}

/// The worst error of each point, by its worst outcome; a cross at `top` for a point
/// with a diverged run.
fn draw_error_points<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    groups: &[Group],
    x: &[f64],
    worst: &[Option<f64>],
    top: f64,
) -> Result<()> {
    let diverged = groups.iter().filter(|g| g.worst_outcome() == Outcome::Diverged).count();
    for outcome in [Outcome::Converged, Outcome::Bounded] {
        let c = outcome_colour(outcome);
        let pts: Vec<(f64, f64)> = groups
            .iter()
            .zip(x)
            .zip(worst)
            .filter(|((g, _), _)| g.worst_outcome() == outcome)
            .filter_map(|((_, &x), e)| e.map(|e| (x, e.max(ERROR_FLOOR_M))))
            .collect();
        let drawn = pts.len();
        let series = chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 6, c.filled()))).map_err(err)?;
        if drawn > 0 {
            series
                .label(format!("worst seed {} ({})", outcome.name(), points(drawn)))
                .legend(move |(x, y)| Circle::new((x + 8, y), 5, c.filled()));
        }
    }
    let c = outcome_colour(Outcome::Diverged);
    let series = chart
        .draw_series(
            groups
                .iter()
                .zip(x)
                .filter(|(g, _)| g.worst_outcome() == Outcome::Diverged)
                .map(|(_, &x)| Cross::new((x, top), 7, ShapeStyle::from(&c).stroke_width(3))),
        )
        .map_err(err)?;
    if diverged > 0 {
        series
            .label(format!("a seed diverged: no steady state ({})", points(diverged)))
            .legend(move |(x, y)| Cross::new((x + 8, y), 5, ShapeStyle::from(&c).stroke_width(2)));
    }
    Ok(())
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, results: &Results) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let point_keys = results.point_keys();
    let seeds = if results.key_index(SEED_KEY).is_some() { "seeds" } else { "runs" };
    if point_keys.is_empty() {
        return draw_error_distribution(root, results, seeds);
    }
    let groups = group_by(results, &point_keys);
    if groups.len() == 1 {
        return draw_error_distribution(root, results, seeds);
    }
    let ErrorAxes { worst, e0, e1, caption, numeric, x, x0, x1, x_desc, labels } =
        ErrorAxes::of(results, &point_keys, &groups, seeds);
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, (e0..e1).log_scale().with_key_points(log_ticks(e0, e1)))
        .map_err(err)?;
    // By index: the points' values under their dots (their index beyond 12 points).
    let tick_label = |v: &f64| {
        let k = v.round();
        if (v - k).abs() > 1e-6 || k < 0.0 || k as usize >= labels.len() {
            String::new()
        } else if labels.len() <= 12 {
            labels[k as usize].clone()
        } else {
            format!("{k}")
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc("worst steady-state error (m)")
        .y_label_formatter(&|e: &f64| short_number(*e))
        .label_style(("sans-serif", 13));
    if !numeric {
        mesh.x_labels(groups.len().min(24)).x_label_formatter(&tick_label);
    }
    mesh.draw().map_err(err)?;
    draw_error_points(&mut chart, &groups, &x, &worst, e1 / 1.3)?;
    super::legend(&mut chart, 14)?;
    root.present().map_err(err)?;
    Ok(())
}

/// One parameter point (only seeds vary): the distribution of the steady-state error.
fn draw_error_distribution<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &Results,
    seeds: &str,
) -> Result<()> {
    let mut errors: Vec<f64> =
        results.runs.iter().filter_map(|r| r.steady_state_error_m).filter(|e| e.is_finite()).collect();
    errors.sort_by(f64::total_cmp);
    let diverged = results.count(Outcome::Diverged);
    let caption = format!(
        "Steady-state formation error over {} {seeds}, campaign {} ({} with a steady state, {diverged} diverged)",
        results.runs.len(),
        results.name,
        errors.len()
    );
    let Some(&worst) = errors.last() else {
        draw_empty(root, &caption, "no run has a steady-state error")?;
        root.present().map_err(err)?;
        return Ok(());
    };
    let mark = (worst, format!("worst over the {seeds}: {worst} m"));
    draw_histogram(root, &caption, "steady-state formation error (m)", &errors, Some(mark))?;
    root.present().map_err(err)?;
    Ok(())
}

/// The cell edges around sorted distinct grid values: halfway to each neighbour.
fn cell_edges(values: &[f64]) -> Vec<(f64, f64)> {
    let half_gap = |k: usize| -> f64 {
        match values.len() {
            1 => 0.05 * values[0].abs().max(1e-3),
            _ if k + 1 < values.len() => (values[k + 1] - values[k]) / 2.0,
            _ => (values[k] - values[k - 1]) / 2.0,
        }
    };
    (0..values.len())
        .map(|k| {
            let right = half_gap(k);
            let left = if k > 0 { (values[k] - values[k - 1]) / 2.0 } else { right };
            (values[k] - left, values[k] + right)
        })
        .collect()
}

fn distinct(mut values: Vec<f64>) -> Vec<f64> {
    values.sort_by(f64::total_cmp);
    values.dedup();
    values
}

/// Draws the markers of one outcome: filled or hollow.
/// Each point's worst outcome at `at(point)`: filled when the certificate accepts all its
/// runs, hollow otherwise.
fn draw_outcomes<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    groups: &[Group],
    at: impl Fn(&Group) -> (f64, f64),
    size: i32,
) -> Result<()> {
    for outcome in Outcome::ALL {
        for filled in [true, false] {
            let pts: Vec<(f64, f64)> = groups
                .iter()
                .filter(|g| g.worst_outcome() == outcome && (g.certified_runs() == g.runs.len()) == filled)
                .map(&at)
                .collect();
            draw_markers(chart, outcome, pts, filled, size)?;
        }
    }
    Ok(())
}

fn draw_markers<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    outcome: Outcome,
    points: Vec<(f64, f64)>,
    filled: bool,
    size: i32,
) -> Result<()> {
    let c = outcome_colour(outcome);
    let style = if filled { c.filled() } else { ShapeStyle::from(&c).stroke_width(2) };
    match outcome {
        Outcome::Converged => chart.draw_series(points.into_iter().map(|p| Circle::new(p, size, style))),
        Outcome::Bounded => chart.draw_series(points.into_iter().map(|p| TriangleMarker::new(p, size + 1, style))),
        Outcome::Diverged => chart.draw_series(
            points.into_iter().map(|p| EmptyElement::at(p) + Rectangle::new([(-size, -size), (size, size)], style)),
        ),
    }
    .map_err(err)?;
    Ok(())
}

/// Pixel-sized marker of an outcome at `(x, y)` of `area`: circle, triangle or square.
fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    outcome: Outcome,
    at: (i32, i32),
    style: ShapeStyle,
    size: i32,
) -> Result<()> {
    match outcome {
        Outcome::Converged => area.draw(&Circle::new(at, size, style)),
        Outcome::Bounded => area.draw(&TriangleMarker::new(at, size + 1, style)),
        Outcome::Diverged => {
            area.draw(&Rectangle::new([(at.0 - size, at.1 - size), (at.0 + size, at.1 + size)], style))
        }
    }
    .map_err(err)
}

/// Ticks of a log axis from `lo` to `hi`: 1, 2, 5 × 10ᵏ, or every digit × 10ᵏ when
/// that gives fewer than four (a range within a decade).
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let decades = lo.log10().floor() as i32..=hi.log10().ceil() as i32;
    let ticks = |mantissas: &[f64]| -> Vec<f64> {
        decades
            .clone()
            .flat_map(|d| mantissas.iter().map(move |m| m * 10f64.powi(d)))
            .filter(|t| (lo..=hi).contains(t))
            .collect()
    };
    let coarse = ticks(&[1.0, 2.0, 5.0]);
    if coarse.len() >= 4 {
        coarse
    } else {
        ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    }
}

/// A tick label with three significant digits at most (a log axis's ticks are products
/// that print as 0.30000000000000004).
fn short_number(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

fn points(n: usize) -> String {
    format!("{n} point{}", if n == 1 { "" } else { "s" })
}

fn draw_region<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, results: &Results, a: usize, b: usize) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let groups = group_by(results, &[a, b]);
    // campaign::run checked that both keys hold numbers.
    let ab = |g: &Group| (g.values[0].number().unwrap_or(f64::NAN), g.values[1].number().unwrap_or(f64::NAN));
    let alphas = distinct(groups.iter().map(|g| ab(g).0).collect());
    let betas = distinct(groups.iter().map(|g| ab(g).1).collect());
    let (a_cells, b_cells) = (cell_edges(&alphas), cell_edges(&betas));
    let cell = |cells: &[(f64, f64)], values: &[f64], v: f64| cells[values.partition_point(|x| *x < v)];
    let others: Vec<&str> =
        results.keys.iter().enumerate().filter(|(i, _)| *i != a && *i != b).map(|(_, k)| k.as_str()).collect();
    let over = match others[..] {
        [] => "its runs".to_string(),
        [SEED_KEY] => format!("its seeds ({SEED_KEY})"),
        _ => others.join(", "),
    };
    let (top, body) = root.split_vertically(44);
    top.titled(&format!("Certified (α, β) region vs simulation, campaign {}", results.name), ("sans-serif", 22))
        .map_err(err)?;
    let (map, side) = body.split_horizontally(body.dim_in_pixel().0 as i32 - 330);
    let x0 = a_cells[0].0;
    let x1 = a_cells[a_cells.len() - 1].1;
    let y0 = b_cells[0].0;
    let y1 = b_cells[b_cells.len() - 1].1;
    let mut chart = ChartBuilder::on(&map)
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("position gain α (gains.alpha)")
        .y_desc("velocity gain β (gains.beta)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    // The certified region: cells whose runs the certificate accepted, shaded.
    let full = COLOURS[3].mix(0.22).filled();
    let partial = COLOURS[3].mix(0.09).filled();
    let mut partly = 0;
    for g in &groups {
        let certified = g.certified_runs();
        if certified == 0 {
            continue;
        }
        partly += usize::from(certified < g.runs.len());
        let (ax, bx) = cell(&a_cells, &alphas, ab(g).0);
        let (ay, by) = cell(&b_cells, &betas, ab(g).1);
        let style = if certified == g.runs.len() { full } else { partial };
        chart.draw_series(std::iter::once(Rectangle::new([(ax, ay), (bx, by)], style))).map_err(err)?;
    }
    let size = (360 / alphas.len().max(betas.len()) as i32).clamp(3, 8);
    draw_outcomes(&mut chart, &groups, ab, size)?;

    draw_region_legend(&side, &groups, &over, (full, partial, partly))?;
    root.present().map_err(err)?;
    Ok(())
}

/// The legend of [`draw_region`], beside the map so that it hides no point: the
/// outcomes, and what the certificate accepts (`shades`: of all, of some runs; how many
/// points it accepts in part).
fn draw_region_legend<DB: DrawingBackend>(
    side: &DrawingArea<DB, Shift>,
    groups: &[Group],
    over: &str,
    (full, partial, partly): (ShapeStyle, ShapeStyle, usize),
) -> Result<()> {
    let text = |t: String, y: i32| side.draw(&Text::new(t, (44, y - 9), ("sans-serif", 15.0))).map_err(err);
    let grey = RGBColor(90, 90, 90);
    let mut y = 30;
    text("worst outcome over".to_string(), y)?;
    // The varied keys, a few to a line.
    let mut wrapped = vec![String::new()];
    for word in format!("{over}:").split_inclusive(", ") {
        if wrapped.last().is_some_and(|l| !l.is_empty() && l.len() + word.len() > 34) {
            wrapped.push(String::new());
        }
        wrapped.last_mut().expect("one line").push_str(word);
    }
    for l in wrapped {
        y += 20;
        text(l, y)?;
    }
    for outcome in Outcome::ALL {
        y += 28;
        draw_marker(side, outcome, (22, y), outcome_colour(outcome).filled(), 7)?;
        let n = groups.iter().filter(|g| g.worst_outcome() == outcome).count();
        text(format!("{} ({})", outcome.name(), points(n)), y)?;
    }
    y += 50;
    text("the certificate accepts".to_string(), y)?;
    let count = |pred: &dyn Fn(&Group) -> bool| points(groups.iter().filter(|g| pred(g)).count());
    let rows = [
        (
            Some(full),
            true,
            format!("all its runs: filled, shaded ({})", count(&|g| g.certified_runs() == g.runs.len())),
        ),
        (None, false, format!("none: hollow ({})", count(&|g| g.certified_runs() == 0))),
        (Some(partial), false, format!("some: hollow, pale ({})", points(partly))),
    ];
    for (k, (shade, filled, label)) in rows.into_iter().enumerate() {
        if k == 2 && partly == 0 {
            break;
        }
        y += 32;
        if let Some(shade) = shade {
            side.draw(&Rectangle::new([(8, y - 13), (36, y + 13)], shade)).map_err(err)?;
        }
        let style = if filled { grey.filled() } else { ShapeStyle::from(&grey).stroke_width(2) };
        draw_marker(side, Outcome::Converged, (22, y), style, 7)?;
        text(label, y)?;
    }
    Ok(())
}
