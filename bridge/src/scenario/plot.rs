//! Plots in the manner of the paper's Figures 15–22: reference against
//! achieved coordinates, spring and damper parts with the intrusion,
//! paths in a plane, the arm angle. Every line has its own style, the same
//! in every plot and named in one legend above the panels (never over the
//! data): the reference dashed grey, avoidance off thin red, avoidance on
//! thick blue, the command light blue; obstacles solid black, safety
//! boundaries dashed orange. Drawn with plotters as SVG, then outlined and
//! rasterised ([`super::render`]).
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
    Damper,
    Obstacle,
    Boundary,
}

impl Style {
    fn color(self) -> RGBColor {
        match self {
            Style::Reference => RGBColor(110, 110, 110),
            Style::Off => RGBColor(200, 40, 40),
            Style::Commanded => RGBColor(140, 170, 235),
            Style::On => RGBColor(30, 80, 200),
            Style::Damper => RGBColor(20, 150, 60),
            Style::Obstacle => RGBColor(30, 30, 30),
            Style::Boundary => RGBColor(230, 126, 34),
        }
    }

    fn width(self) -> u32 {
        match self {
            Style::Commanded => 1,
            Style::On | Style::Obstacle => 3,
            _ => 2,
        }
    }

    fn dashed(self) -> bool {
        matches!(self, Style::Reference | Style::Boundary)
    }
}

/// A labelled line: legend text, points, style.
type Line = (String, Vec<(f64, f64)>, Style);

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

type Err = String;

fn e<E: std::fmt::Debug>(x: E) -> Err {
    format!("{x:?}")
}

/// Header height: the title, then two rows of legend.
const HEADER: u32 = 84;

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

/// A white canvas with the title and the legend on top; returns the area below.
fn titled<'a>(
    svg: &'a mut String,
    size: (u32, u32),
    title: &str,
    legend: &[(String, Style)],
) -> Result<(Area<'a>, Area<'a>), Err> {
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let (top, rest) = root.split_vertically(HEADER);
    top.draw_text(title, &("sans-serif", 20).into_font().color(&BLACK), (20, 8)).map_err(e)?;
    let width = i32::try_from(size.0).unwrap_or(900);
    let (mut x, mut y) = (24i32, 46i32);
    for (label, style) in legend {
        let w = 44 + 6 * i32::try_from(label.chars().count()).unwrap_or(40);
        if x + w > width - 12 && x > 24 {
            (x, y) = (24, y + 20);
        }
        let s = style.color().stroke_width(style.width());
        if style.dashed() {
            top.draw(&DashedPathElement::new(vec![(x, y), (x + 26, y)], 6, 4, s)).map_err(e)?;
        } else {
            top.draw(&PathElement::new(vec![(x, y), (x + 26, y)], s)).map_err(e)?;
        }
        top.draw_text(label, &("sans-serif", 13).into_font().color(&BLACK), (x + 32, y - 7)).map_err(e)?;
        x += w;
    }
    Ok((root, rest))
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
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    // The reference last, dashed over the runs: where a run follows it
    // exactly (avoidance off, most of the time) it still shows.
    let (reference, runs): (Vec<&Line>, Vec<&Line>) =
        lines.iter().partition(|l| matches!(l.2, Style::Reference));
    for (_, d, style) in runs.into_iter().chain(reference) {
        let s = style.color().stroke_width(style.width());
        if style.dashed() {
            c.draw_series(DashedLineSeries::new(d.iter().copied(), 6, 4, s)).map_err(e)?;
        } else {
            c.draw_series(LineSeries::new(d.iter().copied(), s)).map_err(e)?;
        }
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
    let legend = legend_of(panels.iter().flatten());
    let (root, rest) = titled(svg, (900, HEADER + 230 * rows(coords.len())), title, &legend)?;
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
                    ("spring part".to_owned(), series(on, |s| s.spring[z] * 100.0), Style::On),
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
    let legend = legend_of(panels.iter().flatten().flatten());
    let (root, rest) = titled(svg, (900, HEADER + 690 * rows(zones.len())), title, &legend)?;
    let areas = rest.split_evenly((3 * zones.len(), 1));
    for (i, (&z, [p, full, zoom])) in zones.iter().zip(&panels).enumerate() {
        let (y0, y1) = range(ys(p).chain([0.0]), 0.1);
        chart(&areas[3 * i], 0.0..t_end, y0..y1, ("t (s)", &format!("{} parts (cm)", ZONES[z])), p)?;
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
        for (level, style, label) in [
            (
                0.0,
                Style::Obstacle,
                format!("obstacle, met by the tool-tip ball at {} = {:.1} cm", AXES[c], depth * 100.0),
            ),
            (d_r, Style::Boundary, "stand-off d_r from it".to_owned()),
        ] {
            for chain in chains(contour(&vals, &xs, &ys, level)) {
                lines.push((label.clone(), chain, style));
            }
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
    let half = (x1 - x0).max(y1 - y0) / 2.0 * 1.25;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (xr, yr) = (cx - half..cx + half, cy - half..cy + half);
    if let Some(scene) = scene {
        let c = 3 - a - b;
        let depth = on.samples.iter().map(|s| s.achieved[c]).filter(|v| v.is_finite()).sum::<f64>()
            / f64_of(on.samples.len().max(1));
        lines.extend(obstacle_lines(scene, on, (a, b), (c, depth), (&xr, &yr)));
    }
    let legend = legend_of(lines.iter());
    let (root, area) = titled(svg, (760, 766 + HEADER), title, &legend)?;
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
    fn the_window_side_is_drawn_where_the_tool_tip_ball_meets_it_and_d_r_beyond() {
        // Exp. 6's scene: the window's left side is a bar on y = −30 cm of
        // radius 2.5 cm in the plane x = 115 cm. A ball of the tool's
        // radius r in that plane meets it at y = −30 + 2.5 + r, and is
        // d_r = 10 cm from it 10 cm further in (away from the corners).
        let s = crate::scenario::builtin("exp6").unwrap(); // ok: unit test
        let (cycle, _, _) = crate::scenario::run::setup(&s.spec, None, true).unwrap(); // ok: unit test
        let scene = SceneView { db: &cycle.db, arm: cycle.config.arm };
        let r = cycle.db.arms[scene.arm].model.radii.tool * 100.0;
        let lines =
            obstacle_lines(&scene, &Run::default(), (1, 2), (0, 1.15), (&(-30.0..5.0), &(115.0..150.0)));
        for (style, y_want) in [(Style::Obstacle, -27.5 + r), (Style::Boundary, -17.5 + r)] {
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
