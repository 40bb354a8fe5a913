//! The modem channel's figure (`<run>/<law>/frames.csv`, written by `formation-sim run`
//! for modem scenarios): (a) every listening link's delay over time — each delivered
//! frame's travel time d/c + F, and the age of the samples the law uses (the epoch
//! sawtooth, one to two cycles) — and (b) a timeline of each link, cycle by cycle,
//! coloured by what became of its frame.

use super::{err, legend, Run, COLOURS};
use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One row of frames.csv.
pub struct FrameRow {
    pub from: usize,
    pub to: usize,
    pub sent_at: f64,
    pub received_at: f64,
    pub fate: String,
    /// When the law uses the cycle's samples (the next cycle).
    pub used: (f64, f64),
}

pub fn read_frames(path: &Path) -> Result<Vec<FrameRow>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let bad = || {
            anyhow!(
                "{}: line {}: expected cycle,from,to,sent_at,arrives_at,received_at,distance,fate,used_from,used_to",
                path.display(),
                k + 1
            )
        };
        if c.len() != 10 {
            return Err(bad());
        }
        out.push(FrameRow {
            from: c[1].parse().map_err(|_| bad())?,
            to: c[2].parse().map_err(|_| bad())?,
            sent_at: c[3].parse().map_err(|_| bad())?,
            received_at: c[5].parse().map_err(|_| bad())?,
            fate: c[7].to_string(),
            used: (c[8].parse().map_err(|_| bad())?, c[9].parse().map_err(|_| bad())?),
        });
    }
    Ok(out)
}

fn fate_colour(fate: &str) -> RGBColor {
    match fate {
        "delivered" => RGBColor(44, 160, 44),
        "collision" => RGBColor(214, 39, 40),
        "half-duplex" => RGBColor(255, 127, 14),
        "burst" => RGBColor(148, 103, 189),
        "noise" => RGBColor(31, 119, 180),
        "late" => RGBColor(140, 86, 75),
        _ => RGBColor(127, 127, 127), // range
    }
}

const FATES: [&str; 7] = ["delivered", "collision", "half-duplex", "burst", "noise", "late", "range"];

pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frames: &[FrameRow],
    run: &Run,
    law: &str,
) -> Result<()> {
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 * 11 / 20);
    let mut links: Vec<(usize, usize)> = Vec::new();
    for f in frames {
        if !links.contains(&(f.from, f.to)) {
            links.push((f.from, f.to));
        }
    }
    let t_end = run.vehicles[0].col("t")?.last().copied().unwrap_or(1.0);
    draw_delays(&top, frames, run, law, &links, t_end)?;
    draw_timeline(&bottom, frames, &links, t_end)?;
    root.present().map_err(err)?;
    Ok(())
}

/// (a) Delays: the sample age the law uses (from a follower's delay column), and each
/// delivered frame's travel time, per link.
fn draw_delays<DB: DrawingBackend>(
    top: &DrawingArea<DB, Shift>,
    frames: &[FrameRow],
    run: &Run,
    law: &str,
    links: &[(usize, usize)],
    t_end: f64,
) -> Result<()> {
    let age = run.vehicles.get(1).map(|v| (v.col("t"), v.col("delay")));
    let age: Vec<(f64, f64)> = match age {
        Some((Ok(t), Ok(d))) => t.into_iter().zip(d).collect(),
        _ => Vec::new(),
    };
    let y_max =
        age.iter().map(|p| p.1).chain(frames.iter().map(|f| f.received_at - f.sent_at)).fold(1.0, f64::max) * 1.08;
    let mut chart = ChartBuilder::on(top)
        .caption(format!("Modem channel, {law}: (a) delay of every link"), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, 0.0..y_max)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc("delay (s)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(age, ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1)))
        .map_err(err)?
        .label("age of the samples the law uses (epoch sawtooth)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RGBColor(120, 120, 120)));
    for (k, &(from, to)) in links.iter().enumerate() {
        let c = COLOURS[(k + 1) % COLOURS.len()];
        let pts: Vec<(f64, f64)> = frames
            .iter()
            .filter(|f| (f.from, f.to) == (from, to) && f.fate == "delivered")
            .map(|f| (f.received_at, f.received_at - f.sent_at))
            .collect();
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
            .map_err(err)?
            .label(format!("{from}→{to}: frame travel d/c + F"))
            .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
    }
    legend(&mut chart, 13)?;
    Ok(())
}

/// (b) Timeline: one row per link, one bar per cycle, coloured by the frame's fate.
fn draw_timeline<DB: DrawingBackend>(
    bottom: &DrawingArea<DB, Shift>,
    frames: &[FrameRow],
    links: &[(usize, usize)],
    t_end: f64,
) -> Result<()> {
    let rows = links.len().max(1) as f64;
    let mut chart = ChartBuilder::on(bottom)
        .caption("(b) each link, cycle by cycle: what became of its frame", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, -0.5..rows - 0.5)
        .map_err(err)?;
    let names: Vec<String> = links.iter().map(|(a, b)| format!("{a}→{b}")).collect();
    chart
        .configure_mesh()
        .x_desc("time t (s): the cycle's frames are used from its end for one cycle")
        .y_labels(links.len().max(1))
        .y_label_formatter(&|y: &f64| names.get(y.round() as usize).cloned().unwrap_or_default())
        .disable_y_mesh()
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for f in frames {
        let row = links.iter().position(|&l| l == (f.from, f.to)).unwrap_or(0) as f64;
        let (start, end) = (f.used.0, f.used.1.min(t_end));
        if start >= t_end {
            continue;
        }
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(start, row - 0.35), (end, row + 0.35)],
                fate_colour(&f.fate).filled(),
            )))
            .map_err(err)?;
    }
    for fate in FATES {
        if frames.iter().any(|f| f.fate == fate) {
            let c = fate_colour(fate);
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(err)?
                .label(fate)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        }
    }
    legend(&mut chart, 13)?;
    Ok(())
}
