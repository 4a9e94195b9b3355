//! Plots in the manner of the paper's Figures 15–22: reference against
//! achieved coordinates, spring and damper parts, paths in a plane, arm
//! angle — each with avoidance off (red) and on (blue), the reference in
//! grey. Drawn with plotters as SVG, then outlined and rasterised
//! ([`super::render`]).

use super::run::{Run, Sample};
use super::spec::{PlotKind, PlotSpec};
use plotters::prelude::*;

const NAMES: [&str; 7] = ["x", "y", "z", "roll", "pitch", "yaw", "arm angle φ"];
const ZONES: [&str; 3] = ["tool tip", "wrist", "elbow"];
const GREY: RGBColor = RGBColor(140, 140, 140);
const OFF: RGBColor = RGBColor(200, 40, 40);
const ON: RGBColor = RGBColor(30, 80, 200);
const LIGHT_ON: RGBColor = RGBColor(140, 170, 235);
const DAMPER: RGBColor = RGBColor(20, 150, 60);

/// Display units: cm for positions, degrees for angles.
fn scale(i: usize) -> (f64, &'static str) {
    if i < 3 { (100.0, "cm") } else { (180.0 / std::f64::consts::PI, "°") }
}

fn every(run: &Run) -> usize {
    (run.samples.len() / 1500).max(1)
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

type Err = String;

fn e<E: std::fmt::Debug>(x: E) -> Err {
    format!("{x:?}")
}

fn series(run: &Run, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    run.samples.iter().step_by(every(run)).map(|s| (s.t, f(s))).filter(|(_, v)| v.is_finite()).collect()
}

/// Reference/achieved of the given coordinates against time.
/// A labelled line: legend text, points, colour.
type Line = (&'static str, Vec<(f64, f64)>, RGBColor);

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// A white canvas with the title on top; returns the area below it.
fn titled<'a>(svg: &'a mut String, size: (u32, u32), title: &str) -> Result<(Area<'a>, Area<'a>), Err> {
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (top, rest) = root.split_vertically(40);
    top.draw_text(title, &("sans-serif", 20).into_font().color(&BLACK), (20, 10)).map_err(e)?;
    Ok((root, rest))
}

/// Axes with their labels, the lines with a legend, and a grey zero line when asked.
fn chart(
    area: &Area<'_>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    labels: (&str, &str),
    lines: &[Line],
    zero: bool,
) -> Result<(), Err> {
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x.clone(), y)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    if zero {
        c.draw_series(LineSeries::new([(x.start, 0.0), (x.end, 0.0)], GREY.stroke_width(1))).map_err(e)?;
    }
    for (label, d, color) in lines.iter().cloned() {
        c.draw_series(LineSeries::new(d, color.stroke_width(2)))
            .map_err(e)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)
}

/// A panel count as a pixel multiplier (at most 7 coordinates or 3 zones).
fn rows(n: usize) -> u32 {
    u32::try_from(n.min(16)).unwrap_or(16)
}

fn ys(lines: &[Line]) -> impl Iterator<Item = f64> + '_ {
    lines.iter().flat_map(|(_, d, _)| d.iter().map(|p| p.1))
}

/// Reference/achieved of the given coordinates against time.
fn coordinates(svg: &mut String, title: &str, off: &Run, on: &Run, coords: &[usize]) -> Result<(), Err> {
    let (root, rest) = titled(svg, (900, 40 + 230 * rows(coords.len())), title)?;
    let t_end = on.samples.last().map_or(1.0, |s| s.t);
    for (area, &c) in rest.split_evenly((coords.len(), 1)).iter().zip(coords) {
        let (k, unit) = scale(c);
        let lines = [
            ("reference", series(on, |s| s.reference[c] * k), GREY),
            ("achieved, avoidance off", series(off, |s| s.achieved[c] * k), OFF),
            ("commanded, avoidance on", series(on, |s| s.commanded[c] * k), LIGHT_ON),
            ("achieved, avoidance on", series(on, |s| s.achieved[c] * k), ON),
        ];
        let (y0, y1) = range(ys(&lines));
        chart(area, 0.0..t_end, y0..y1, ("t (s)", &format!("{} ({unit})", NAMES[c])), &lines, false)?;
    }
    root.present().map_err(e)
}

/// Spring and damper parts (avoidance on) and the intrusion (on and off) of each zone that saw an obstacle.
fn parts(svg: &mut String, title: &str, off: &Run, on: &Run) -> Result<(), Err> {
    let zones: Vec<usize> =
        (0..3).filter(|&z| on.samples.iter().any(|s| s.spring[z] != 0.0 || s.damper[z] != 0.0)).collect();
    let zones = if zones.is_empty() { vec![0] } else { zones };
    let (root, rest) = titled(svg, (900, 40 + 460 * rows(zones.len())), title)?;
    let t_end = on.samples.last().map_or(1.0, |s| s.t);
    let panels = rest.split_evenly((2 * zones.len(), 1));
    for (i, &z) in zones.iter().enumerate() {
        let parts = [
            ("spring part", series(on, |s| s.spring[z] * 100.0), ON),
            ("damper part", series(on, |s| s.damper[z] * 100.0), DAMPER),
        ];
        let intrusion = [
            ("intrusion, avoidance off", series(off, |s| s.intrusion[z] * 100.0), OFF),
            ("intrusion, avoidance on", series(on, |s| s.intrusion[z] * 100.0), ON),
        ];
        for (area, lines, ylabel) in [
            (&panels[2 * i], &parts, format!("{} perturbation parts (cm)", ZONES[z])),
            (&panels[2 * i + 1], &intrusion, format!("{} intrusion d_r − d (cm)", ZONES[z])),
        ] {
            let (y0, y1) = range(ys(lines).chain([0.0]));
            chart(area, 0.0..t_end, y0..y1, ("t (s)", &ylabel), lines, true)?;
        }
    }
    root.present().map_err(e)
}

/// The tool path in a plane (axes `a`, `b` ∈ 0..3), equal scales.
fn path(svg: &mut String, title: &str, off: &Run, on: &Run, a: usize, b: usize) -> Result<(), Err> {
    let (root, area) = titled(svg, (760, 800), title)?;
    let pts = |run: &Run, f: fn(&Sample) -> [f64; 7]| -> Vec<(f64, f64)> {
        run.samples
            .iter()
            .step_by(every(run))
            .map(|s| (f(s)[a] * 100.0, f(s)[b] * 100.0))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    let lines = [
        ("reference", pts(on, |s| s.reference), GREY),
        ("avoidance off", pts(off, |s| s.achieved), OFF),
        ("avoidance on", pts(on, |s| s.achieved), ON),
    ];
    let (x0, x1) = range(lines.iter().flat_map(|(_, d, _)| d.iter().map(|p| p.0)));
    let (y0, y1) = range(ys(&lines));
    // Equal scales: widen the narrower range.
    let half = (x1 - x0).max(y1 - y0) / 2.0;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let axis = ["x", "y", "z"];
    let labels = (format!("{} (cm)", axis[a]), format!("{} (cm)", axis[b]));
    chart(&area, cx - half..cx + half, cy - half..cy + half, (&labels.0, &labels.1), &lines, false)?;
    root.present().map_err(e)
}

/// Draw one plot as SVG (with text), and its file stem.
pub fn draw(
    spec: &PlotSpec,
    scenario: &str,
    title: &str,
    off: &Run,
    on: &Run,
) -> Result<(String, String), Err> {
    let mut svg = String::new();
    let stem = match spec.kind {
        PlotKind::Coordinates => {
            let cs = spec.coordinates.clone().unwrap_or_else(|| vec![0, 1, 2]);
            coordinates(&mut svg, &format!("{title}: reference and achieved"), off, on, &cs)?;
            let names: Vec<String> = cs.iter().map(|c| c.to_string()).collect();
            format!("{scenario}-coordinates-{}", names.join(""))
        }
        PlotKind::Parts => {
            parts(&mut svg, &format!("{title}: spring and damper parts"), off, on)?;
            format!("{scenario}-parts")
        }
        PlotKind::ArmAngle => {
            coordinates(&mut svg, &format!("{title}: arm angle"), off, on, &[6])?;
            format!("{scenario}-arm-angle")
        }
        PlotKind::Path => {
            let plane = spec.plane.as_deref().unwrap_or("xy");
            let idx = |c: u8| usize::from(c - b'x');
            let p = plane.as_bytes();
            path(&mut svg, &format!("{title}: tool path in {plane}"), off, on, idx(p[0]), idx(p[1]))?;
            format!("{scenario}-path-{plane}")
        }
    };
    Ok((stem, svg))
}
