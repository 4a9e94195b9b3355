//! Plots in the manner of the paper's Figures 15–22: reference against
//! achieved coordinates, spring and damper parts with the intrusion,
//! paths in a plane, the arm angle, and each object's clearance against
//! time. Every line has its own style, the same in every plot and named in
//! a legend above its own panel (never over the data): the reference
//! dashed grey, avoidance off thin red, avoidance on thick blue, the
//! command light blue, the spring part purple, the damper part green;
//! obstacles solid black, safety boundaries dashed orange, the guard's
//! floor dotted dark red. Tick labels never read "-0". Drawn with plotters
//! as SVG, then outlined and rasterised ([`super::render`]).
//!
//! Where the quantity is a position or a distance the obstacle and the
//! stand-off are drawn: the simulations' wall and boundary ([`Mark`]s),
//! the intrusion's zero (the safety boundary), and in a path plot the
//! curves where a ball of the tool's radius, centred in the plot's plane at
//! the tool's mean depth, touches each obstacle and where it is d_r from it
//! (contours of [`controller::detection::point_distance`]).

use super::run::{Mark, Run, Sample};
use super::spec::{PlotKind, PlotSpec};
use controller::Vec3;
use controller::detection::{Database, point_distance};
use plotters::element::DashedPathElement;
use plotters::prelude::*;

const NAMES: [&str; 7] = ["x", "y", "z", "roll", "pitch", "yaw", "arm angle φ"];
const ZONES: [&str; 3] = ["tool tip", "wrist", "elbow"];
const AXES: [&str; 3] = ["x", "y", "z"];

/// How a line is drawn (one style per kind of line, in every plot).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Style {
    Reference,
    Off,
    Commanded,
    On,
    Spring,
    Damper,
    Obstacle,
    Boundary,
    Floor,
}

impl Style {
    fn color(self) -> RGBColor {
        match self {
            Style::Reference => RGBColor(110, 110, 110),
            Style::Off => RGBColor(200, 40, 40),
            Style::Commanded => RGBColor(140, 170, 235),
            Style::On => RGBColor(30, 80, 200),
            Style::Spring => RGBColor(130, 60, 170),
            Style::Damper => RGBColor(20, 150, 60),
            Style::Obstacle => RGBColor(30, 30, 30),
            Style::Boundary => RGBColor(230, 126, 34),
            Style::Floor => RGBColor(140, 20, 20),
        }
    }

    fn width(self) -> u32 {
        match self {
            Style::Commanded => 1,
            Style::On | Style::Obstacle => 3,
            _ => 2,
        }
    }

    /// Dash and gap lengths (px) of a dashed style.
    fn dashes(self) -> Option<(u32, u32)> {
        match self {
            Style::Reference | Style::Boundary => Some((6, 4)),
            Style::Floor => Some((2, 3)),
            _ => None,
        }
    }
}

/// A labelled line: legend text, points, style.
type Line = (String, Vec<(f64, f64)>, Style);

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

type Err = String;

fn e<E: std::fmt::Debug>(x: E) -> Err {
    format!("{x:?}")
}

/// Header height: the title.
const HEADER: u32 = 40;

/// A legend row's height (px).
const LEGEND_ROW: u32 = 20;

/// Display units: cm for positions, degrees for angles.
fn scale(i: usize) -> (f64, &'static str) {
    if i < 3 { (100.0, "cm") } else { (180.0 / std::f64::consts::PI, "°") }
}

fn every(run: &Run) -> usize {
    (run.samples.len() / 1500).max(1)
}

/// The finite values' range, padded by 8 %, at least `min_span` wide (a
/// coordinate that barely moves is not magnified into noise).
fn range(vals: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let (mid, span) = ((lo + hi) / 2.0, (hi - lo).max(min_span));
    let pad = span * 0.08;
    (mid - span / 2.0 - pad, mid + span / 2.0 + pad)
}

fn series(run: &Run, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    run.samples.iter().step_by(every(run)).map(|s| (s.t, f(s))).filter(|(_, v)| v.is_finite()).collect()
}

fn ys(lines: &[Line]) -> impl Iterator<Item = f64> + '_ {
    lines.iter().flat_map(|(_, d, _)| d.iter().map(|p| p.1))
}

/// A panel count as a pixel multiplier (at most 7 coordinates or 3 zones).
fn rows(n: usize) -> u32 {
    u32::try_from(n.min(16)).unwrap_or(16)
}

/// A white canvas with the title on top; returns the area below.
fn titled<'a>(svg: &'a mut String, size: (u32, u32), title: &str) -> Result<(Area<'a>, Area<'a>), Err> {
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (top, rest) = root.split_vertically(HEADER);
    top.draw_text(title, &("sans-serif", 20).into_font().color(&BLACK), (20, 8)).map_err(e)?;
    Ok((root, rest))
}

/// The legend entries laid out in rows across `width`: (row, x) per entry.
fn legend_layout(legend: &[(String, Style)], width: i32) -> Vec<(i32, i32)> {
    let (mut x, mut row) = (24i32, 0i32);
    legend
        .iter()
        .map(|(label, _)| {
            let w = 44 + 6 * i32::try_from(label.chars().count()).unwrap_or(40);
            if x + w > width - 12 && x > 24 {
                (x, row) = (24, row + 1);
            }
            let at = (row, x);
            x += w;
            at
        })
        .collect()
}

/// A panel's own legend in a strip above it (its lines, each label
/// once); returns the area left for the chart.
fn legend_strip<'a>(area: &Area<'a>, lines: &[Line]) -> Result<Area<'a>, Err> {
    let legend = legend_of(lines.iter());
    let width = i32::try_from(area.dim_in_pixel().0).unwrap_or(900);
    let at = legend_layout(&legend, width);
    let rows = at.last().map_or(0, |(r, _)| r + 1);
    let height = u32::try_from(rows).unwrap_or(0) * LEGEND_ROW + 6;
    let (top, rest) = area.split_vertically(height);
    for ((label, style), (row, x)) in legend.iter().zip(at) {
        let y = 12 + row * i32::try_from(LEGEND_ROW).unwrap_or(20);
        let s = style.color().stroke_width(style.width());
        match style.dashes() {
            Some((on, off)) => {
                top.draw(&DashedPathElement::new(vec![(x, y), (x + 26, y)], on, off, s)).map_err(e)?
            }
            None => top.draw(&PathElement::new(vec![(x, y), (x + 26, y)], s)).map_err(e)?,
        }
        top.draw_text(label, &("sans-serif", 13).into_font().color(&BLACK), (x + 32, y - 7)).map_err(e)?;
    }
    Ok(rest)
}

/// A tick label with as many decimals as the axis span needs, and never
/// "-0" (a value that rounds to zero is written without its sign).
fn tick(v: f64, span: f64) -> String {
    // A tick step is about a tenth of the span: as many decimals as it needs.
    let mut decimals = 0;
    let mut step = if span > 0.0 && span.is_finite() { span / 10.0 } else { 0.1 };
    while step < 1.0 && decimals < 4 {
        step *= 10.0;
        decimals += 1;
    }
    let text = format!("{v:.decimals$}");
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_owned()
    } else {
        text
    }
}

/// The legend of a set of panels: each label once, in order.
fn legend_of<'a>(panels: impl Iterator<Item = &'a Line>) -> Vec<(String, Style)> {
    let mut out: Vec<(String, Style)> = Vec::new();
    for (label, d, style) in panels {
        if !d.is_empty() && !out.iter().any(|(l, _)| l == label) {
            out.push((label.clone(), *style));
        }
    }
    out
}

/// Axes with their labels and the lines, each in its style.
fn chart(
    area: &Area<'_>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    labels: (&str, &str),
    lines: &[Line],
) -> Result<(), Err> {
    let area = legend_strip(area, lines)?;
    let (xs, ys) = (x.end - x.start, y.end - y.start);
    let mut c = ChartBuilder::on(&area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .x_label_formatter(&|v| tick(*v, xs))
        .y_label_formatter(&|v| tick(*v, ys))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    // The reference last, dashed over the runs: where a run follows it
    // exactly (avoidance off, most of the time) it still shows.
    let (reference, runs): (Vec<&Line>, Vec<&Line>) =
        lines.iter().partition(|l| matches!(l.2, Style::Reference));
    for (_, d, style) in runs.into_iter().chain(reference) {
        let s = style.color().stroke_width(style.width());
        match style.dashes() {
            Some((on, off)) => {
                c.draw_series(DashedLineSeries::new(d.iter().copied(), on, off, s)).map_err(e)?
            }
            None => c.draw_series(LineSeries::new(d.iter().copied(), s)).map_err(e)?,
        };
    }
    Ok(())
}

/// Split a series where it leaves `y` (so that a zoomed panel clips its
/// lines instead of pulling them onto its border).
fn within(d: &[(f64, f64)], y: &std::ops::Range<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for p in d {
        if y.contains(&p.1) {
            if let Some(last) = out.last_mut() {
                last.push(*p);
            }
        } else if out.last().is_some_and(|l| !l.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|l| l.len() > 1);
    out
}

/// A mark as a line across the time axis.
fn mark_line(m: &Mark, t_end: f64) -> Line {
    let (k, unit) = scale(m.coordinate);
    let style = if m.obstacle { Style::Obstacle } else { Style::Boundary };
    (
        format!("{} ({:.2} {unit})", m.label, m.value * k),
        vec![(0.0, m.value * k), (t_end, m.value * k)],
        style,
    )
}

/// Reference, command and achieved values of the given coordinates against
/// time, with the marks that fall on each.
fn coordinates(svg: &mut String, title: &str, off: &Run, on: &Run, coords: &[usize]) -> Result<(), Err> {
    let t_end = on.samples.last().map_or(1.0, |s| s.t);
    let panels: Vec<Vec<Line>> = coords
        .iter()
        .map(|&c| {
            let (k, _) = scale(c);
            let mut lines = vec![
                ("reference".to_owned(), series(on, |s| s.reference[c] * k), Style::Reference),
                ("achieved, avoidance off".to_owned(), series(off, |s| s.achieved[c] * k), Style::Off),
                ("commanded, avoidance on".to_owned(), series(on, |s| s.commanded[c] * k), Style::Commanded),
                ("achieved, avoidance on".to_owned(), series(on, |s| s.achieved[c] * k), Style::On),
            ];
            lines.extend(on.marks.iter().filter(|m| m.coordinate == c).map(|m| mark_line(m, t_end)));
            lines
        })
        .collect();
    let (root, rest) = titled(svg, (900, HEADER + 250 * rows(coords.len())), title)?;
    for ((area, &c), lines) in rest.split_evenly((coords.len(), 1)).iter().zip(coords).zip(&panels) {
        let (_, unit) = scale(c);
        let (y0, y1) = range(ys(lines), 1.0);
        chart(area, 0.0..t_end, y0..y1, ("t (s)", &format!("{} ({unit})", NAMES[c])), lines)?;
    }
    root.present().map_err(e)
}

/// Spring and damper parts (avoidance on), the intrusion (on and off) with
/// the safety boundary e = 0, and the intrusion with avoidance on scaled to
/// its own data, for each zone that saw an obstacle.
fn parts(svg: &mut String, title: &str, off: &Run, on: &Run) -> Result<(), Err> {
    let zones: Vec<usize> =
        (0..3).filter(|&z| on.samples.iter().any(|s| s.spring[z] != 0.0 || s.damper[z] != 0.0)).collect();
    let zones = if zones.is_empty() { vec![0] } else { zones };
    let t_end = on.samples.last().map_or(1.0, |s| s.t);
    let boundary = || ("safety boundary (e = 0)".to_owned(), vec![(0.0, 0.0), (t_end, 0.0)], Style::Boundary);
    let panels: Vec<[Vec<Line>; 3]> = zones
        .iter()
        .map(|&z| {
            let on_e = series(on, |s| s.intrusion[z] * 100.0);
            [
                vec![
                    ("spring part".to_owned(), series(on, |s| s.spring[z] * 100.0), Style::Spring),
                    ("damper part".to_owned(), series(on, |s| s.damper[z] * 100.0), Style::Damper),
                ],
                vec![
                    boundary(),
                    (
                        "intrusion, avoidance off".to_owned(),
                        series(off, |s| s.intrusion[z] * 100.0),
                        Style::Off,
                    ),
                    ("intrusion, avoidance on".to_owned(), on_e.clone(), Style::On),
                ],
                vec![boundary(), ("intrusion, avoidance on".to_owned(), on_e, Style::On)],
            ]
        })
        .collect();
    let (root, rest) = titled(svg, (900, HEADER + 750 * rows(zones.len())), title)?;
    let areas = rest.split_evenly((3 * zones.len(), 1));
    for (i, (&z, [p, full, zoom])) in zones.iter().zip(&panels).enumerate() {
        let (y0, y1) = range(ys(p).chain([0.0]), 0.1);
        // Every zone's parts are distances its point Q is to gain (the
        // wrist's and the elbow's as Q's travel, not as angles).
        let label = format!("{} parts, Q's travel (cm)", ZONES[z]);
        chart(&areas[3 * i], 0.0..t_end, y0..y1, ("t (s)", &label), p)?;
        let (y0, y1) = range(ys(full).chain([0.0]), 0.1);
        chart(
            &areas[3 * i + 1],
            0.0..t_end,
            y0..y1,
            ("t (s)", &format!("{} intrusion d_r − d (cm)", ZONES[z])),
            full,
        )?;
        // Zoomed on the intrusion with avoidance on: from a little below
        // zero to above its peak, however small the peak is.
        let peak = ys(&zoom[1..]).fold(0.0f64, f64::max).max(0.01);
        let y = -peak..peak * 1.3;
        let clipped: Vec<Line> = zoom
            .iter()
            .flat_map(|(l, d, s)| within(d, &y).into_iter().map(move |part| (l.clone(), part, *s)))
            .collect();
        let label = format!("{} e, avoidance on (cm)", ZONES[z]);
        chart(&areas[3 * i + 2], 0.0..t_end, y, ("t (s)", &label), &clipped)?;
    }
    root.present().map_err(e)
}

/// The objects a clearance plot shows: those that came within the
/// detection threshold in either run, nearest first, at most six.
fn clearance_objects(off: &Run, on: &Run) -> Vec<usize> {
    let least = |run: &Run, j: usize| {
        run.distance.iter().filter_map(|d| d.get(j)).fold(f64::INFINITY, |a, b| a.min(*b))
    };
    let mut near: Vec<(usize, f64)> = (0..on.objects.len())
        .map(|j| (j, least(off, j).min(least(on, j))))
        .filter(|(_, d)| d.is_finite())
        .collect();
    near.sort_by(|a, b| a.1.total_cmp(&b.1));
    near.into_iter().take(6).map(|(j, _)| j).collect()
}

/// Each near object's least distance to the arm against time (cm), with
/// avoidance off and on, its stand-off d_r and the guard's floor
/// (`floor_fraction`·d_r).
fn clearance(svg: &mut String, title: &str, off: &Run, on: &Run, floor_fraction: f64) -> Result<(), Err> {
    let objects = clearance_objects(off, on);
    let t_end = on.samples.last().map_or(1.0, |s| s.t);
    let dist = |run: &Run, j: usize| -> Vec<(f64, f64)> {
        let step = every(run);
        run.samples
            .iter()
            .zip(&run.distance)
            .step_by(step)
            .filter_map(|(s, d)| d.get(j).map(|d| (s.t, d * 100.0)))
            .filter(|(_, v)| v.is_finite())
            .collect()
    };
    let n = objects.len().max(1);
    let (root, rest) = titled(svg, (900, HEADER + 250 * rows(n)), title)?;
    let areas = rest.split_evenly((n, 1));
    if objects.is_empty() {
        let msg = "no object came within the detection threshold";
        areas[0].draw_text(msg, &("sans-serif", 15).into_font().color(&BLACK), (24, 24)).map_err(e)?;
    }
    for (area, &j) in areas.iter().zip(&objects) {
        let d_r = on.stand_off.get(j).copied().unwrap_or(0.0) * 100.0;
        let lines = vec![
            ("stand-off d_r".to_owned(), vec![(0.0, d_r), (t_end, d_r)], Style::Boundary),
            (
                format!("the guard's floor ({:.0} % of d_r)", floor_fraction * 100.0),
                vec![(0.0, d_r * floor_fraction), (t_end, d_r * floor_fraction)],
                Style::Floor,
            ),
            ("avoidance off".to_owned(), dist(off, j), Style::Off),
            ("avoidance on".to_owned(), dist(on, j), Style::On),
        ];
        // From the surface (or below it, a signed wall distance) to twice
        // the stand-off: what lies beyond is out of the zone, and clipped.
        let low = ys(&lines).fold(0.0f64, f64::min);
        let y = if low < 0.0 { low - 0.5 } else { 0.0 }..(d_r * 2.0).max(1.0);
        let clipped: Vec<Line> = lines
            .iter()
            .flat_map(|(l, d, s)| within(d, &y).into_iter().map(move |part| (l.clone(), part, *s)))
            .collect();
        let label = format!("{}: distance (cm)", on.objects.get(j).map_or("?", String::as_str));
        chart(area, 0.0..t_end, y, ("t (s)", &label), &clipped)?;
    }
    root.present().map_err(e)
}

/// What a path plot needs to draw the obstacles: the scene and the arm.
#[derive(Debug, Clone, Copy)]
pub struct SceneView<'a> {
    /// The scene's database (other arms where the scenario starts them).
    pub db: &'a Database,
    /// The arm whose tool path is drawn.
    pub arm: usize,
}

/// A segment of a contour, in the plot's units.
type Seg = [(f64, f64); 2];

/// Marching squares: the segments where the grid's values cross `level`
/// (`vals[i·n + j]` at `(xs[i], ys[j])`).
fn contour(vals: &[f64], xs: &[f64], ys: &[f64], level: f64) -> Vec<Seg> {
    let n = ys.len();
    let v = |i: usize, j: usize| vals[i * n + j] - level;
    let mut out = Vec::new();
    for i in 0..xs.len().saturating_sub(1) {
        for j in 0..n.saturating_sub(1) {
            let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            if c.iter().any(|&(a, b)| !v(a, b).is_finite()) {
                continue;
            }
            let mut pts = Vec::with_capacity(4);
            for k in 0..4 {
                let ((ia, ja), (ib, jb)) = (c[k], c[(k + 1) % 4]);
                let (va, vb) = (v(ia, ja), v(ib, jb));
                if (va < 0.0) != (vb < 0.0) {
                    let s = va / (va - vb);
                    pts.push((xs[ia] + s * (xs[ib] - xs[ia]), ys[ja] + s * (ys[jb] - ys[ja])));
                }
            }
            for pair in pts.chunks_exact(2) {
                out.push([pair[0], pair[1]]);
            }
        }
    }
    out
}

/// Join contour segments that share end points into polylines (so that a
/// dashed curve is dashed along its length, not per cell).
fn chains(mut segs: Vec<Seg>) -> Vec<Vec<(f64, f64)>> {
    let same = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9;
    // A grid point on the level gives zero-length pieces: nothing to draw.
    segs.retain(|[p, q]| !same(*p, *q));
    let mut out = Vec::new();
    while let Some([p, q]) = segs.pop() {
        let mut chain = std::collections::VecDeque::from([p, q]);
        loop {
            let (head, tail) = (chain[0], chain[chain.len() - 1]);
            let Some(i) = segs
                .iter()
                .position(|[a, b]| same(*a, tail) || same(*b, tail) || same(*a, head) || same(*b, head))
            else {
                break;
            };
            let [a, b] = segs.swap_remove(i);
            if same(a, tail) {
                chain.push_back(b);
            } else if same(b, tail) {
                chain.push_back(a);
            } else if same(a, head) {
                chain.push_front(b);
            } else {
                chain.push_front(a);
            }
        }
        out.push(chain.into_iter().collect());
    }
    out
}

/// Each obstacle's surface and stand-off as met by the tool-tip ball in the
/// plane (axes `a`, `b`) at `depth` along the third axis, over the view (cm).
fn obstacle_lines(
    scene: &SceneView<'_>,
    on: &Run,
    (a, b): (usize, usize),
    (c, depth): (usize, f64),
    view: (&std::ops::Range<f64>, &std::ops::Range<f64>),
) -> Vec<Line> {
    const N: usize = 121;
    let grid = |r: &std::ops::Range<f64>| -> Vec<f64> {
        (0..N).map(|i| r.start + (r.end - r.start) * f64_of(i) / f64_of(N - 1)).collect()
    };
    let (xs, ys) = (grid(view.0), grid(view.1));
    let radius = scene.db.arms.get(scene.arm).map_or(0.0, |arm| arm.model.radii.tool);
    let mut lines = Vec::new();
    for (j, o) in scene.db.objects.iter().enumerate() {
        if o.arm == Some(scene.arm) {
            continue;
        }
        let mut vals = Vec::with_capacity(N * N);
        for x in &xs {
            for y in &ys {
                let mut p = Vec3::zeros();
                (p[a], p[b], p[c]) = (x / 100.0, y / 100.0, depth);
                vals.push(point_distance(scene.db, j, &p, radius) * 100.0);
            }
        }
        let d_r = on.stand_off.get(j).copied().unwrap_or(o.stand_off) * 100.0;
        // The object itself where the plane cuts it; where it does not (a
        // frame in front of the path), where the tool-tip ball meets it.
        let section = chains(contour(&vals, &xs, &ys, -radius * 100.0));
        let (surface, label) = if section.is_empty() {
            (
                chains(contour(&vals, &xs, &ys, 0.0)),
                format!(
                    "obstacle as the tool-tip ball (r {:.1} cm) meets it at {} = {:.1} cm",
                    radius * 100.0,
                    AXES[c],
                    depth * 100.0
                ),
            )
        } else {
            (section, format!("obstacle, its section at {} = {:.1} cm", AXES[c], depth * 100.0))
        };
        lines.extend(surface.into_iter().map(|chain| (label.clone(), chain, Style::Obstacle)));
        for chain in chains(contour(&vals, &xs, &ys, d_r)) {
            lines.push(("the tool tip's stand-off d_r from it".to_owned(), chain, Style::Boundary));
        }
    }
    lines
}

fn f64_of(i: usize) -> f64 {
    u32::try_from(i).map_or(f64::MAX, f64::from)
}

/// The tool path in a plane (axes `a`, `b` ∈ 0..3), equal scales, with the
/// obstacles where the scene is known.
fn path(
    svg: &mut String,
    title: &str,
    off: &Run,
    on: &Run,
    (a, b): (usize, usize),
    scene: Option<&SceneView<'_>>,
) -> Result<(), Err> {
    let pts = |run: &Run, f: fn(&Sample) -> [f64; 7]| -> Vec<(f64, f64)> {
        run.samples
            .iter()
            .step_by(every(run))
            .map(|s| (f(s)[a] * 100.0, f(s)[b] * 100.0))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    let mut lines = vec![
        ("reference".to_owned(), pts(on, |s| s.reference), Style::Reference),
        ("avoidance off".to_owned(), pts(off, |s| s.achieved), Style::Off),
        ("avoidance on".to_owned(), pts(on, |s| s.achieved), Style::On),
    ];
    let (x0, x1) = range(lines.iter().flat_map(|(_, d, _)| d.iter().map(|p| p.0)), 1.0);
    let (y0, y1) = range(ys(&lines), 1.0);
    // Equal scales: widen the narrower range, and leave room for the
    // obstacles beside the path.
    let half = (x1 - x0).max(y1 - y0) / 2.0 * 1.5;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (xr, yr) = (cx - half..cx + half, cy - half..cy + half);
    if let Some(scene) = scene {
        let c = 3 - a - b;
        let depth = on.samples.iter().map(|s| s.achieved[c]).filter(|v| v.is_finite()).sum::<f64>()
            / f64_of(on.samples.len().max(1));
        lines.extend(obstacle_lines(scene, on, (a, b), (c, depth), (&xr, &yr)));
    }
    let (root, area) = titled(svg, (760, 800 + HEADER), title)?;
    let labels = (format!("{} (cm)", AXES[a]), format!("{} (cm)", AXES[b]));
    chart(&area, xr, yr, (&labels.0, &labels.1), &lines)?;
    root.present().map_err(e)
}

/// Draw one plot as SVG (with text), and its file stem. `scene` lets a path
/// plot draw the obstacles.
pub fn draw(
    spec: &PlotSpec,
    scenario: &str,
    title: &str,
    off: &Run,
    on: &Run,
    scene: Option<&SceneView<'_>>,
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
            coordinates(&mut svg, &format!("{title}: reference and achieved φ"), off, on, &[6])?;
            format!("{scenario}-arm-angle")
        }
        PlotKind::Clearance => {
            let fraction = controller::guard::GuardParams::default().floor_fraction;
            clearance(&mut svg, &format!("{title}: clearance per object"), off, on, fraction)?;
            format!("{scenario}-clearance")
        }
        PlotKind::Path => {
            let plane = spec.plane.as_deref().unwrap_or("xy");
            let idx = |c: u8| usize::from(c - b'x');
            let p = plane.as_bytes();
            let axes = (idx(p[0]), idx(p[1]));
            path(&mut svg, &format!("{title}: tool path in {plane}"), off, on, axes, scene)?;
            format!("{scenario}-path-{plane}")
        }
    };
    Ok((stem, svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clearance_plot_shows_the_near_objects_nearest_first_with_d_r_and_the_floor() {
        let mut off = Run { objects: vec!["far".into(), "near".into(), "never".into()], ..Run::default() };
        off.stand_off = vec![0.1, 0.1, 0.1];
        for k in 0..100 {
            let t = f64::from(k) * 0.01;
            off.samples.push(Sample { t, ..Sample::default() });
            off.distance.push(vec![0.3, 0.2 - t * 0.15, f64::INFINITY]);
        }
        let mut on = off.clone();
        on.distance.iter_mut().for_each(|d| d[1] = d[1].max(0.1));
        assert_eq!(clearance_objects(&off, &on), vec![1, 0], "within the threshold, nearest first");
        let mut svg = String::new();
        clearance(&mut svg, "t", &off, &on, 0.5).unwrap(); // ok: unit test
        for want in ["near: distance (cm)", "far: distance (cm)", "stand-off d_r", "floor (50 % of d_r)"] {
            assert!(svg.contains(want), "{want}");
        }
        assert!(!svg.contains("never"), "an object never near is not drawn");
    }

    #[test]
    fn tick_labels_never_read_minus_zero_and_carry_the_decimals_the_span_needs() {
        assert_eq!(tick(-0.0001, 0.3), "0.00");
        assert_eq!(tick(-0.0, 10.0), "0");
        assert_eq!(tick(-0.05, 0.3), "-0.05");
        assert_eq!(tick(25.0, 50.0), "25");
        assert_eq!(tick(2.5, 5.0), "2.5");
        assert_eq!(tick(f64::NAN, f64::NAN), "NaN");
    }

    #[test]
    fn a_contour_of_a_distance_field_is_its_level_set() {
        // The distance to the origin: the level-1 contour lies on the unit circle.
        let xs: Vec<f64> = (0..41).map(|i| -2.0 + 0.1 * f64_of(i)).collect();
        let vals: Vec<f64> = xs.iter().flat_map(|x| xs.iter().map(move |y| (x * x + y * y).sqrt())).collect();
        let segs = contour(&vals, &xs, &xs, 1.0);
        assert!(segs.len() > 30, "{} segments", segs.len());
        for [p, q] in segs {
            for (x, y) in [p, q] {
                assert!(((x * x + y * y).sqrt() - 1.0).abs() < 0.01, "({x}, {y})");
            }
        }
    }

    #[test]
    fn contour_segments_join_into_one_closed_curve() {
        let xs: Vec<f64> = (0..41).map(|i| -2.0 + 0.1 * f64_of(i)).collect();
        let vals: Vec<f64> = xs.iter().flat_map(|x| xs.iter().map(move |y| (x * x + y * y).sqrt())).collect();
        let segs = contour(&vals, &xs, &xs, 1.0);
        let n = segs.len();
        let c = chains(segs);
        assert_eq!(c.len(), 1, "one circle");
        assert!(c[0].len() > n - 8 && c[0].len() <= n + 1, "{} points of {n} segments", c[0].len());
        assert!(c[0][0] == c[0][c[0].len() - 1], "closed");
    }

    #[test]
    fn the_window_side_is_drawn_as_itself_and_the_stand_off_where_the_tool_tip_ball_keeps_d_r() {
        // Exp. 6's scene: the window's left side is a bar on y = −30 cm of
        // radius 2.5 cm in the plane x = 115 cm. Cut in that plane, the
        // bar's surface is at y = −30 + 2.5; a ball of the tool's radius
        // r there is d_r = 10 cm from it at y = −27.5 + r + 10 (away from
        // the corners).
        let s = crate::scenario::builtin("exp6").unwrap(); // ok: unit test
        let (cycle, _, _) = crate::scenario::run::setup(&s.spec, None, true).unwrap(); // ok: unit test
        let scene = SceneView { db: &cycle.db, arm: cycle.config.arm };
        let r = cycle.db.arms[scene.arm].model.radii.tool * 100.0;
        let lines =
            obstacle_lines(&scene, &Run::default(), (1, 2), (0, 1.15), (&(-30.0..5.0), &(115.0..150.0)));
        for (style, y_want) in [(Style::Obstacle, -27.5), (Style::Boundary, -17.5 + r)] {
            let ys: Vec<f64> = lines
                .iter()
                .filter(|l| l.2 == style)
                .flat_map(|l| l.1.iter())
                .filter(|(y, z)| (125.0..135.0).contains(z) && *y < -5.0)
                .map(|p| p.0)
                .collect();
            assert!(ys.len() > 5, "{style:?}: {} points", ys.len());
            for y in ys {
                assert!((y - y_want).abs() < 0.05, "{style:?} at y = {y} cm, want {y_want}");
            }
        }
    }

    #[test]
    fn a_series_leaving_the_view_is_split_not_pulled_to_its_border() {
        let d = [(0.0, 0.0), (1.0, 0.5), (2.0, 5.0), (3.0, 0.5), (4.0, 0.2)];
        let parts = within(&d, &(-1.0..1.0));
        assert_eq!(parts, vec![vec![(0.0, 0.0), (1.0, 0.5)], vec![(3.0, 0.5), (4.0, 0.2)]]);
    }
}
