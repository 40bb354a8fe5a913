//! `formation-figures`: turns a run folder (`formation-sim run`, or a distributed run's
//! folder in the same layout) into the paper's figures (PNG and SVG) and a report.
//!
//! Figures follow the paper's numbering: 3 topology, 4–5 tracks, 6–9 states, 10–11
//! accelerations, 12–13 linear control inputs, 14–16 thrusts and rudders with limits,
//! 17–20 the baseline's states; plus the formation error of both controllers and, given
//! `--region`, the LMI region map written by `lmi-tool ranges`.
//!
//! `formation-figures campaign RESULTS.csv` draws a campaign's figures instead
//! (formation-figures/campaign.rs).

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use formation::control::ControlLaw;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "formation-figures",
    version,
    about = "Draw the paper's figures from a run folder, or a campaign's from its result file",
    // `formation-figures campaign FILE` is the subcommand; any other first argument is a
    // run folder (a folder named `campaign` is `./campaign`).
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run folder: pd/ and/or baseline/ sub-folders of auv<id>.csv (formation-sim run,
    /// formation-bag export), or auv<id>.csv at the top (a distributed run folder).
    #[arg(default_value = "runs/paper")]
    run: PathBuf,
    /// Output folder (default: <run>/figures).
    #[arg(long)]
    out: Option<PathBuf>,
    /// CSV of an (α, β) region map from `lmi-tool ranges` (columns alpha,beta,certified).
    #[arg(long)]
    region: Option<PathBuf>,
    /// Controller that ran, for the titles of a distributed run folder (its CSV does not
    /// say; pd/ and baseline/ sub-folders are named by it).
    #[arg(long, default_value = "pd")]
    controller: ControlLaw,
}

#[derive(Subcommand)]
enum Command {
    /// Draw a campaign's figures from its result CSV and print the agreement table.
    ///
    /// The figures (convergence time, worst-case error over seeds, the certified (α, β)
    /// region vs the simulated outcomes) go to DIR, the agreement table of the certificate
    /// against the outcomes to stdout as Markdown.
    Campaign {
        /// Result CSV of `formation-sim campaign` or `formation-sim campaign-merge`.
        results: PathBuf,
        /// Output folder (default: <folder of RESULTS>/figures).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// A CSV table of numbers with named columns.
struct Table {
    index: HashMap<String, usize>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| anyhow!("{}: empty file", path.display()))?;
        let index = header.split(',').enumerate().map(|(i, c)| (c.trim().to_string(), i)).collect();
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let row: Result<Vec<f64>, _> = line.split(',').map(|x| x.trim().parse::<f64>()).collect();
            rows.push(row.map_err(|e| anyhow!("{}: line {}: {e}", path.display(), k + 2))?);
        }
        Ok(Table { index, rows })
    }

    /// Replaces column `name` with `values` (one per row).
    fn set_col(&mut self, name: &str, values: &[f64]) -> Result<()> {
        let i = *self.index.get(name).ok_or_else(|| anyhow!("column `{name}` missing"))?;
        if values.len() != self.rows.len() {
            bail!("column `{name}`: {} values for {} rows", values.len(), self.rows.len());
        }
        for (r, v) in self.rows.iter_mut().zip(values) {
            r[i] = *v;
        }
        Ok(())
    }

    fn col(&self, name: &str) -> Result<Vec<f64>> {
        let i = *self.index.get(name).ok_or_else(|| anyhow!("column `{name}` missing"))?;
        Ok(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// One controller's run: a table per vehicle (index = id).
struct Run {
    vehicles: Vec<Table>,
}

impl Run {
    fn read(dir: &Path) -> Result<Option<Run>> {
        if !dir.join("auv0.csv").exists() {
            return Ok(None);
        }
        let mut vehicles = Vec::new();
        while dir.join(format!("auv{}.csv", vehicles.len())).exists() {
            vehicles.push(Table::read(&dir.join(format!("auv{}.csv", vehicles.len())))?);
        }
        Ok(Some(Run { vehicles }))
    }
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
];

fn colour(id: usize) -> RGBColor {
    COLOURS[id % COLOURS.len()]
}

fn label(id: usize) -> String {
    if id == 0 {
        "leader (AUV 0)".into()
    } else {
        format!("follower AUV {id}")
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6 * lo.abs().max(1.0)).max(1e-9);
    (lo - pad, hi + pad)
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// The legend box every figure uses.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    font_size: u32,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw()
        .map_err(err)
}

/// A panel: a column, its axis label, and limit lines to draw.
struct Panel {
    column: &'static str,
    axis: &'static str,
    limits: Option<f64>,
}

fn panel(column: &'static str, axis: &'static str) -> Panel {
    Panel { column, axis, limits: None }
}

/// A figure of stacked time-series panels.
struct Figure {
    name: String,
    title: String,
    panels: Vec<Panel>,
    followers_only: bool,
    /// Drawn from the baseline run (Figs. 17–20) instead of the main one.
    baseline: bool,
    t_max: Option<f64>,
}

/// Figs. 6–20 of the paper (and a rudder detail), in order.
// long-function: a flat table, one entry per figure of the paper in its order; split, the
// figures' numbers and panels would no longer be read side by side.
fn time_series_figures() -> Vec<Figure> {
    let fig = |name: &str, title: &str, panels, followers_only| Figure {
        name: name.into(),
        title: title.into(),
        panels,
        followers_only,
        baseline: false,
        t_max: None,
    };
    let thrust = |column, axis| Panel { column, axis, limits: Some(1000.0) };
    let rudder = |column, axis| Panel { column, axis, limits: Some(35.0) };
    let states = |first: u32, baseline: bool| -> Vec<Figure> {
        let figures = [
            (
                "positions",
                "positions",
                vec![panel("x", "north x (m)"), panel("y", "east y (m)"), panel("z", "depth z (m)")],
            ),
            ("attitudes", "attitudes", vec![panel("theta", "pitch θ (rad)"), panel("psi", "heading ψ (rad)")]),
            (
                "linear_velocities",
                "linear velocities (body)",
                vec![panel("u", "surge u (m/s)"), panel("v", "sway v (m/s)"), panel("w", "heave w (m/s)")],
            ),
            (
                "angular_velocities",
                "angular velocities (body)",
                vec![panel("q", "pitch rate q (rad/s)"), panel("r", "yaw rate r (rad/s)")],
            ),
        ];
        (first..)
            .zip(figures)
            .map(|(number, (suffix, what, panels))| Figure {
                baseline,
                ..fig(&format!("fig{number:02}_{suffix}"), &format!("Fig. {number} — {what}"), panels, false)
            })
            .collect()
    };
    let mut figures = states(6, false);
    figures.extend([
        fig(
            "fig10_linear_accelerations",
            "Fig. 10 — linear accelerations η̈ of the followers (world frame)",
            vec![panel("x_ddot", "ẍ (m/s²)"), panel("y_ddot", "ÿ (m/s²)"), panel("z_ddot", "z̈ (m/s²)")],
            true,
        ),
        fig(
            "fig11_angular_accelerations",
            "Fig. 11 — angular accelerations of the followers",
            vec![panel("theta_ddot", "θ̈ (rad/s²)"), panel("psi_ddot", "ψ̈ (rad/s²)")],
            true,
        ),
        fig(
            "fig12_control_linear",
            "Fig. 12 — linear control inputs U of the double integrator",
            vec![panel("U_x", "U_x (m/s²)"), panel("U_y", "U_y (m/s²)"), panel("U_z", "U_z (m/s²)")],
            true,
        ),
        fig(
            "fig13_control_angular",
            "Fig. 13 — angular control inputs U",
            vec![panel("U_theta", "U_θ (rad/s²)"), panel("U_psi", "U_ψ (rad/s²)")],
            true,
        ),
        fig("fig14_thrust_surge", "Fig. 14 — surge thrust T_u of the followers", vec![thrust("T_u", "T_u (N)")], true),
        fig(
            "fig15_thrust_sway_heave",
            "Fig. 15 — sway and heave thrusts",
            vec![thrust("T_v", "T_v (N)"), thrust("T_w", "T_w (N)")],
            true,
        ),
        fig(
            "fig16_rudders",
            "Fig. 16 — rudder angles",
            vec![rudder("delta_s_deg", "stern planes δ_s (°)"), rudder("delta_r_deg", "vertical rudder δ_r (°)")],
            true,
        ),
        Figure {
            t_max: Some(400.0),
            ..fig(
                "fig16b_rudders_first_400s",
                "Fig. 16 (detail) — rudder angles, first 400 s",
                vec![rudder("delta_s_deg", "stern planes δ_s (°)"), rudder("delta_r_deg", "vertical rudder δ_r (°)")],
                true,
            )
        },
    ]);
    figures.extend(states(17, true));
    figures
}

/// Stacked time-series panels, one line per vehicle.
fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    run: &Run,
    vehicles: &[usize],
    panels: &[Panel],
    t_max: Option<f64>,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(40);
    top.titled(title, ("sans-serif", 24)).map_err(err)?;
    let areas = body.split_evenly((panels.len(), 1));
    for (k, (area, p)) in areas.iter().zip(panels).enumerate() {
        draw_panel(area, p, run, vehicles, t_max, (k == 0, k + 1 == panels.len()))?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// (t, value) points of one line.
type Points = Vec<(f64, f64)>;

/// Each vehicle's (t, column) points up to `t_max`.
fn panel_series(run: &Run, vehicles: &[usize], column: &str, t_max: Option<f64>) -> Result<Vec<(usize, Points)>> {
    let mut series = Vec::new();
    for &id in vehicles {
        let t = run.vehicles[id].col("t")?;
        let y = run.vehicles[id].col(column)?;
        series.push((id, t.into_iter().zip(y).filter(|(t, _)| t_max.is_none_or(|m| *t <= m)).collect()));
    }
    Ok(series)
}

/// One panel of [`draw_panels`]: `(first, last)`: the legend goes on the first, the time
/// axis on the last.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    run: &Run,
    vehicles: &[usize],
    t_max: Option<f64>,
    (first, last): (bool, bool),
) -> Result<()> {
    let series = panel_series(run, vehicles, p.column, t_max)?;
    let (t0, t1) = range(series.iter().flat_map(|(_, s)| s.iter().map(|p| p.0)));
    let mut yr = range(series.iter().flat_map(|(_, s)| s.iter().map(|p| p.1)));
    if let Some(l) = p.limits {
        yr = (yr.0.min(-l * 1.08), yr.1.max(l * 1.08));
    }
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(if last { 36 } else { 22 })
        .y_label_area_size(78)
        .build_cartesian_2d(t0.max(0.0)..t1, yr.0..yr.1)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(p.axis).label_style(("sans-serif", 14)).light_line_style(WHITE.mix(0.0));
    if last {
        mesh.x_desc("time t (s)");
    }
    mesh.draw().map_err(err)?;
    if let Some(l) = p.limits {
        let grey = ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2);
        chart.draw_series(LineSeries::new(vec![(t0.max(0.0), -l), (t1, -l)], grey)).map_err(err)?;
        chart
            .draw_series(LineSeries::new(vec![(t0.max(0.0), l), (t1, l)], grey))
            .map_err(err)?
            .label(format!("limit ±{l}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], grey));
    }
    for (id, pts) in series {
        let c = colour(id);
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(1)))
            .map_err(err)?
            .label(label(id))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ShapeStyle::from(&c).stroke_width(2)));
    }
    if first {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn draw_topology<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, switches: &Table, end: f64) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let t = switches.col("t")?;
    let m = switches.col("mode")?;
    let mut pts = Vec::new();
    for k in 0..t.len() {
        if t[k] >= end {
            break;
        }
        if let Some(last) = pts.last().copied() {
            let (_, y): (f64, f64) = last;
            pts.push((t[k], y));
        }
        pts.push((t[k], m[k]));
    }
    if let Some(&(_, y)) = pts.last() {
        pts.push((end, y));
    }
    let mut chart = ChartBuilder::on(root)
        .caption("Fig. 3 — Markov-switching topology, first 800 s", ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..end, 0.5..4.5)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("active topology G_k")
        .y_labels(4)
        .y_label_formatter(&|y: &f64| format!("G{}", y.round() as i64))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    chart.draw_series(LineSeries::new(pts, ShapeStyle::from(&COLOURS[2]).stroke_width(1))).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn draw_tracks_3d<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let cols: Result<Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>> =
        run.vehicles.iter().map(|v| Ok((v.col("x")?, v.col("y")?, v.col("z")?))).collect();
    let cols = cols?;
    let xr = range(cols.iter().flat_map(|c| c.0.iter().copied()));
    let yr = range(cols.iter().flat_map(|c| c.1.iter().copied()));
    let zr = range(cols.iter().flat_map(|c| c.2.iter().copied()));
    // Depth is drawn downwards: plot −z as height.
    let mut chart = ChartBuilder::on(root)
        .caption("Fig. 4 — 3-D tracks (north x, east y, height −z; m)", ("sans-serif", 24))
        .margin(20)
        .build_cartesian_3d(xr.0..xr.1, -zr.1..-zr.0, yr.0..yr.1)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart.configure_axes().label_style(("sans-serif", 13)).draw().map_err(err)?;
    for (id, (x, y, z)) in cols.iter().enumerate() {
        let c = colour(id);
        let pts: Vec<(f64, f64, f64)> = (0..x.len()).map(|k| (x[k], -z[k], y[k])).collect();
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(1)))
            .map_err(err)?
            .label(label(id))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ShapeStyle::from(&c).stroke_width(2)));
    }
    legend(&mut chart, 13)?;
    root.present().map_err(err)?;
    Ok(())
}

fn draw_top_view<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let cols: Result<Vec<(Vec<f64>, Vec<f64>)>> = run.vehicles.iter().map(|v| Ok((v.col("x")?, v.col("y")?))).collect();
    let cols = cols?;
    let xr = range(cols.iter().flat_map(|c| c.0.iter().copied()));
    let yr = range(cols.iter().flat_map(|c| c.1.iter().copied()));
    // Equal scales: north up, east right.
    let half = (xr.1 - xr.0).max(yr.1 - yr.0) / 2.0;
    let (cx, cy) = ((xr.0 + xr.1) / 2.0, (yr.0 + yr.1) / 2.0);
    let mut chart = ChartBuilder::on(root)
        .caption("Fig. 5 — tracks seen from above", ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(cy - half..cy + half, cx - half..cx + half)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("east y (m)")
        .y_desc("north x (m)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (id, (x, y)) in cols.iter().enumerate() {
        let c = colour(id);
        let pts: Vec<(f64, f64)> = y.iter().copied().zip(x.iter().copied()).collect();
        let start = pts[0];
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(1)))
            .map_err(err)?
            .label(label(id))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ShapeStyle::from(&c).stroke_width(2)));
        chart.draw_series(std::iter::once(Circle::new(start, 4, c.filled()))).map_err(err)?;
    }
    legend(&mut chart, 13)?;
    root.present().map_err(err)?;
    Ok(())
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[(&str, &Run)]) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let mut series = Vec::new();
    for (name, run) in runs {
        for id in 1..run.vehicles.len() {
            let t = run.vehicles[id].col("t")?;
            let e = run.vehicles[id].col("formation_error")?;
            series.push((*name, id, t.into_iter().zip(e).map(|(t, e)| (t, e.max(1e-3))).collect::<Vec<_>>()));
        }
    }
    let (t0, t1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.0)));
    let (e0, e1) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1)));
    let e0 = (series.iter().flat_map(|s| s.2.iter().map(|p| p.1)).fold(f64::INFINITY, f64::min) * 0.8)
        .max(1e-3)
        .min(e0.max(1e-3));
    let mut chart = ChartBuilder::on(root)
        .caption("Formation error ‖p_i − p_0 − d_i‖ (solid: PD law, dashed: baseline)", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0.max(0.0)..t1, (e0..e1).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("formation error (m)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (name, id, pts) in series {
        let c = colour(id);
        let style = ShapeStyle::from(&c).stroke_width(1);
        let legend = format!("{} — {}", label(id), name);
        if name == "baseline" {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(err)?
                .label(legend)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(err)?
                .label(legend)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
        }
    }
    legend(&mut chart, 12)?;
    root.present().map_err(err)?;
    Ok(())
}

fn draw_region<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, table: &Table) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let a = table.col("alpha")?;
    let b = table.col("beta")?;
    let c = table.col("certified")?;
    let ar = range(a.iter().copied());
    let br = range(b.iter().copied());
    let mut chart = ChartBuilder::on(root)
        .caption("LMI region map: certified (α, β) at fixed γ", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(ar.0..ar.1, br.0..br.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("position gain α")
        .y_desc("velocity gain β")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let (yes, no): (Vec<usize>, Vec<usize>) = (0..a.len()).partition(|&k| c[k] > 0.5);
    chart
        .draw_series(yes.iter().map(|&k| Circle::new((a[k], b[k]), 3, COLOURS[3].filled())))
        .map_err(err)?
        .label("certified")
        .legend(|(x, y)| Circle::new((x + 8, y), 4, COLOURS[3].filled()));
    chart
        .draw_series(no.iter().map(|&k| Cross::new((a[k], b[k]), 3, COLOURS[1])))
        .map_err(err)?
        .label("not certified")
        .legend(|(x, y)| Cross::new((x + 8, y), 4, COLOURS[1]));
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Renders one figure as `<name>.png` and `<name>.svg`.
macro_rules! both {
    ($out:expr, $name:expr, $size:expr, |$root:ident| $body:expr) => {{
        let png = $out.join(format!("{}.png", $name));
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $body.with_context(|| format!("{}", png.display()))?;
        }
        let svg = $out.join(format!("{}.svg", $name));
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $body.with_context(|| format!("{}", svg.display()))?;
        }
        $name.to_string()
    }};
}

// Declared after `both!`, which the campaign figures use too. The files sit in
// formation-figures/ so that cargo does not take them for binaries of their own.
#[path = "formation-figures/campaign.rs"]
mod campaign;
#[path = "formation-figures/campaign_plots.rs"]
mod campaign_plots;
#[path = "formation-figures/modem_links.rs"]
mod modem_links;

fn load_font() -> Result<()> {
    let path =
        std::env::var("FORMATION_FONT").unwrap_or_else(|_| "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf".into());
    let bytes = std::fs::read(&path).map_err(|e| {
        anyhow!("cannot read the figure font {path}: {e}; install fonts-dejavu-core (scripts/setup.sh does) or set FORMATION_FONT to a .ttf file")
    })?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into_boxed_slice()))
        .map_err(|_| anyhow!("{path} is not a usable TrueType font; set FORMATION_FONT to a .ttf file"))?;
    Ok(())
}

/// Gives SIGPIPE back its default disposition, which Rust's runtime sets to "ignore":
/// then output piped into a reader that closes early (`| head -1`) ends the program
/// quietly by the signal, as for any Unix filter, instead of a panic in `println!`.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> std::process::ExitCode {
    restore_default_sigpipe();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// A distributed run folder (launch-scripts/formation.sh): auv<id>.csv at the top, the
/// formation errors in formation_errors.csv (the channel computes them; the vehicles
/// leave their column 0), no switches.csv (the topology column has the switches on the
/// recorded grid).
fn read_distributed(dir: &Path) -> Result<Option<(Run, Table)>> {
    let Some(mut run) = Run::read(dir)? else { return Ok(None) };
    let errors = Table::read(&dir.join("formation_errors.csv"))?;
    for (id, table) in run.vehicles.iter_mut().enumerate().skip(1) {
        table.set_col("formation_error", &errors.col(&format!("auv{id}"))?)?;
    }
    let lead = &run.vehicles[0];
    let (t, mode) = (lead.col("t")?, lead.col("topology")?);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (k, (t, m)) in t.iter().zip(&mode).enumerate() {
        if k == 0 || mode[k - 1] != *m {
            rows.push(vec![*t, *m]);
        }
    }
    let index = HashMap::from([("t".to_string(), 0), ("mode".to_string(), 1)]);
    Ok(Some((run, Table { index, rows })))
}

fn run(cli: Cli) -> Result<()> {
    if let Some(Command::Campaign { results, out }) = &cli.command {
        return campaign::run(results, out.as_deref());
    }
    load_font()?;
    let (pd, baseline, distributed_switches) = read_runs(&cli.run, cli.controller)?;
    let Some(main) = pd.as_ref().or(baseline.as_ref()) else {
        bail!(
            "{} holds no auv0.csv, pd/auv0.csv or baseline/auv0.csv; run `formation-sim run --out {}` (or the \
             distributed formation, or `formation-bag export`) first",
            cli.run.display(),
            cli.run.display()
        );
    };
    let main_law = if pd.is_some() { ControlLaw::Pd } else { ControlLaw::Baseline };
    let labelled = |law: ControlLaw, name: &str| match certificate_label(&cli.run, law) {
        Some(label) => format!("{name}, {label}"),
        None => name.to_string(),
    };
    let main_name = labelled(main_law, if pd.is_some() { "PD law (eq. 27)" } else { "baseline (ref. [13])" });
    let main_name = main_name.as_str();
    let baseline_name = labelled(ControlLaw::Baseline, "baseline controller of ref. [13]");
    let out = cli.out.clone().unwrap_or_else(|| cli.run.join("figures"));
    std::fs::create_dir_all(&out)?;
    let wide = (1400, 900);
    let mut made = Vec::new();
    let switches_dir = if pd.is_some() { "pd" } else { "baseline" };
    let switches = match distributed_switches {
        Some(t) => t,
        None => Table::read(&cli.run.join(switches_dir).join("switches.csv"))?,
    };
    let end = switches.col("t")?.last().copied().unwrap_or(800.0);
    made.push(both!(out, "fig03_topology", (1400, 500), |root| draw_topology(&root, &switches, end)));
    made.push(both!(out, "fig04_tracks_3d", (1200, 1000), |root| draw_tracks_3d(&root, main)));
    made.push(both!(out, "fig05_tracks_top", (1000, 1000), |root| draw_top_view(&root, main)));
    let baseline_run = baseline.as_ref().filter(|_| pd.is_some()).map(|b| (b, baseline_name.as_str()));
    made.extend(draw_time_series(&out, (main, main_name), baseline_run)?);
    let mut both_runs = Vec::new();
    let (pd_label, baseline_label) = (labelled(ControlLaw::Pd, "PD"), labelled(ControlLaw::Baseline, "baseline"));
    if let Some(p) = &pd {
        both_runs.push((pd_label.as_str(), p));
    }
    if let Some(b) = &baseline {
        both_runs.push((baseline_label.as_str(), b));
    }
    made.push(both!(out, "formation_error", wide, |root| draw_errors(&root, &both_runs)));
    // The modem channel's links (in-process runs of a modem scenario write frames.csv).
    let frames_csv = cli.run.join(switches_dir).join("frames.csv");
    if frames_csv.exists() {
        let frames = modem_links::read_frames(&frames_csv)?;
        made.push(both!(out, "modem_links", wide, |root| modem_links::draw(&root, &frames, main, main_name)));
    }
    if let Some(region) = &cli.region {
        let table = Table::read(region)?;
        made.push(both!(out, "lmi_region", (1000, 800), |root| draw_region(&root, &table)));
    }
    write_report(&cli.run, &out, &made)?;
    println!("{} figures (PNG and SVG) and report.md in {}/", made.len(), out.display());
    Ok(())
}

/// The PD and baseline runs of a run folder, and the switches of a distributed run
/// folder (one law's, `controller`: an exported bag or a distributed run).
#[allow(clippy::type_complexity)]
fn read_runs(dir: &Path, controller: ControlLaw) -> Result<(Option<Run>, Option<Run>, Option<Table>)> {
    Ok(match read_distributed(dir)? {
        Some((run, switches)) if controller == ControlLaw::Baseline => (None, Some(run), Some(switches)),
        Some((run, switches)) => (Some(run), None, Some(switches)),
        None => (Run::read(&dir.join("pd"))?, Run::read(&dir.join("baseline"))?, None),
    })
}

/// Figs. 6–20 (`time_series_figures`) of the main run; those of the baseline (Figs.
/// 17–20) only when both runs are there (`baseline`). Returns the names drawn.
fn draw_time_series(
    out: &Path,
    (main, main_name): (&Run, &str),
    baseline: Option<(&Run, &str)>,
) -> Result<Vec<String>> {
    let all: Vec<usize> = (0..main.vehicles.len()).collect();
    let followers: Vec<usize> = (1..main.vehicles.len()).collect();
    let mut made = Vec::new();
    for spec in time_series_figures() {
        let (run, name) = match (spec.baseline, baseline) {
            (true, None) => continue,
            (true, Some(b)) => b,
            (false, _) => (main, main_name),
        };
        let vehicles = if spec.followers_only { &followers } else { &all };
        let title = format!("{}, {name}", spec.title);
        let size = if spec.panels.len() == 1 { (1400, 500) } else { (1400, 900) };
        made.push(both!(out, &spec.name, size, |root| draw_panels(
            &root,
            &title,
            run,
            vehicles,
            &spec.panels,
            spec.t_max
        )));
    }
    Ok(made)
}

/// Which certificate a law's run used, for titles and legends: from the exported bag's
/// `<law>/certificate.txt` or summary.md (distributed runs), else from `formation-sim run
/// --certify`'s summary.json; `None` when the run folder does not say.
fn certificate_label(run: &Path, law: ControlLaw) -> Option<String> {
    let dir = run.join(law.name());
    if let Ok(text) = std::fs::read_to_string(dir.join("certificate.txt")) {
        return Some(if text.starts_with("certified") {
            format!("certified for the {law} law")
        } else {
            "NOT certified (ran uncertified)".into()
        });
    }
    if std::fs::read_to_string(dir.join("summary.md")).is_ok_and(|s| s.contains("none recorded")) {
        return Some("uncertified (no certificate recorded)".into());
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).ok()?).ok()?;
    let entry = summary["controllers"].as_array()?.iter().find(|c| c["law"] == law.name())?;
    match entry["certificate"]["verdict"].as_str()? {
        "certified" => Some(format!("certified for the {law} law")),
        "not_certified" => Some("NOT certified".into()),
        _ => None,
    }
}

fn write_report(run: &Path, out: &Path, figures: &[String]) -> Result<()> {
    let mut text = String::from("# Run report\n\n");
    // formation-sim writes one summary.md for both controllers; formation-bag export
    // one per controller folder.
    let summaries: Vec<String> = [run.join("summary.md"), run.join("pd/summary.md"), run.join("baseline/summary.md")]
        .iter()
        .filter_map(|p| std::fs::read_to_string(p).ok())
        .collect();
    if summaries.is_empty() {
        text += "(no summary.md in the run folder)\n";
    }
    for summary in summaries {
        text += &summary.replacen("# ", "## Scenario: ", 1);
        text += "\n";
    }
    for law in ControlLaw::ALL {
        if let Ok(cert) = std::fs::read_to_string(run.join(law.name()).join("certificate.txt")) {
            text += &format!("\n## Certificate of the {law} law\n\n```\n{}\n```\n", cert.trim_end());
        }
    }
    text += "\n## Figures\n\n";
    for f in figures {
        text += &format!("### {f}\n\n![{f}]({f}.png)\n\n");
    }
    std::fs::write(out.join("report.md"), text)?;
    Ok(())
}
