//! The Popov plot of the avoidance loop, in the manner of the paper's
//! Figure 9 (docs/method.md §7): `Re W(jω)` against `ω·Im W(jω)` (eqs.
//! 17–18) over six decades of ω, the real axis, and — when the plot crosses
//! it (eq. 19) — the point `−1/k_max` (eq. 21) with the Popov line through
//! it. Drawn with plotters like the scenario plots, so it has labelled ticks
//! and goes through [`super::render`] to an outlined SVG and a PNG.

use controller::avoidance::stability::{Loop, Popov};
use plotters::prelude::*;

const CURVE: RGBColor = RGBColor(31, 95, 191);
const LINE: RGBColor = RGBColor(192, 57, 43);
const AXIS: RGBColor = RGBColor(136, 136, 136);

/// Samples of the plot: ω log-spaced over 10⁻³…10³ times the inner loop's
/// corner √b.
fn samples(l: &Loop) -> Vec<(f64, f64)> {
    let w0 = l.b.sqrt();
    (0..=600)
        .map(|i| {
            let w = w0 * 10f64.powf(-3.0 + 6.0 * f64::from(i) / 600.0);
            (l.re_w(w), l.omega_im_w(w))
        })
        .collect()
}

/// The view: the samples, the origin and `−1/k_max`, padded by 10 %.
fn view(pts: &[(f64, f64)], cross: Option<f64>) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (x, y) in pts.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(*x), x1.max(*x), y0.min(*y), y1.max(*y));
    }
    if let Some(c) = cross {
        x0 = x0.min(c);
    }
    let (px, py) = ((x1 - x0) * 0.1 + 1e-9, (y1 - y0) * 0.1 + 1e-9);
    (x0 - px..x1 + px, y0 - py..y1 + py)
}

/// The Popov line through `(−1/k_max, 0)`, tangent to the plot where it
/// crosses the real axis, clipped to the view (plotters would pull a point
/// outside the view onto its border and so bend the line).
fn popov_line(
    l: &Loop,
    c: f64,
    omega_o: f64,
    x: &std::ops::Range<f64>,
    y: &std::ops::Range<f64>,
) -> [(f64, f64); 2] {
    let h = omega_o * 1e-4;
    let (xa, ya) = (l.re_w(omega_o - h), l.omega_im_w(omega_o - h));
    let (xb, yb) = (l.re_w(omega_o + h), l.omega_im_w(omega_o + h));
    let slope = (yb - ya) / (xb - xa);
    let (mut lo, mut hi) = (x.start, x.end);
    if slope.abs() > 1e-12 {
        // Where the line leaves the view through its bottom and top.
        let (xa, xb) = (c + y.start / slope, c + y.end / slope);
        lo = lo.max(xa.min(xb));
        hi = hi.min(xa.max(xb));
    }
    [(lo, slope * (lo - c)), (hi, slope * (hi - c))]
}

/// Draw the plot as an SVG with text (800 × 560).
pub fn draw(l: &Loop, p: &Popov) -> Result<String, String> {
    let e = |x: &dyn std::fmt::Debug| format!("{x:?}");
    let pts = samples(l);
    let cross = p.k_max.map(|k| -1.0 / k);
    let (xr, yr) = view(&pts, cross);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let title = match p.k_max {
            Some(k) => format!("Popov plot (Fig. 9): crosses at −1/k_max = {:.4}, k_max = {k:.4}", -1.0 / k),
            None => "Popov plot (Fig. 9): never crosses the real axis, k_max infinite".to_owned(),
        };
        let caption = format!("a = {}, b = {}, k_p = {}, k_i = {}", l.a, l.b, l.kp, l.ki);
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d(xr.clone(), yr.clone())
            .map_err(|x| e(&x))?;
        c.configure_mesh()
            .x_desc(format!("Re W(jω)      ({caption})"))
            .y_desc("ω·Im W(jω)")
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|x| e(&x))?;
        let axis = AXIS.stroke_width(1);
        c.draw_series(LineSeries::new([(xr.start, 0.0), (xr.end, 0.0)], axis)).map_err(|x| e(&x))?;
        c.draw_series(LineSeries::new([(0.0, yr.start), (0.0, yr.end)], axis)).map_err(|x| e(&x))?;
        c.draw_series(LineSeries::new(pts.iter().copied(), CURVE.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("W(jω), ω from 10⁻³·√b to 10³·√b")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], CURVE.stroke_width(2)));
        if let (Some(cx), Some(wo)) = (cross, p.omega_o) {
            let ends = popov_line(l, cx, wo, &xr, &yr);
            c.draw_series(DashedLineSeries::new(ends, 8, 5, LINE.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label("Popov line through −1/k_max")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], LINE.stroke_width(2)));
            c.draw_series([Circle::new((cx, 0.0), 5, LINE.filled())]).map_err(|x| e(&x))?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // ok: unit test
    use super::*;

    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.to_owned()))
            .collect()
    }

    #[test]
    fn a_crossing_plot_has_labelled_ticks_the_crossing_point_and_the_popov_line() {
        // The worked example of docs/method.md §7: a = 10, b = 25, k_p = 0,
        // k_i = 2 crosses at ω_o = 5 with Re W = −0.2, so −1/k_max = −0.2.
        let l = Loop::new(10.0, 25.0, 0.0, 2.0).unwrap(); // ok: unit test
        let svg = draw(&l, &l.popov()).unwrap(); // ok: unit test
        let t = texts(&svg);
        let numbers = t.iter().filter(|s| s.trim().parse::<f64>().is_ok()).count();
        assert!(numbers >= 8, "tick labels on both axes: {t:?}");
        assert!(t.iter().any(|s| s.contains("−1/k_max = -0.2000")), "{t:?}");
        assert!(t.iter().any(|s| s.contains("Re W(jω)")) && t.iter().any(|s| s.contains("ω·Im W(jω)")));
        assert!(t.iter().any(|s| s.contains("Popov line")), "legend names the line: {t:?}");
        assert!(svg.contains("<circle"), "the crossing point is drawn");
        // The dashed line is many short strokes in the line's colour.
        assert!(svg.matches("#C0392B").count() >= 10, "dashes of the Popov line");
    }

    #[test]
    fn the_popov_line_is_the_tangent_at_the_crossing_and_stays_inside_the_view() {
        // Worked example: the tangent at ω_o = 5 has slope 2.5 (so q = 0.4
        // in Re W − q·ω·Im W + 1/k > 0), and the plot lies right of it.
        let l = Loop::new(10.0, 25.0, 0.0, 2.0).unwrap(); // ok: unit test
        let (xr, yr) = view(&samples(&l), Some(-0.2));
        let [(x0, y0), (x1, y1)] = popov_line(&l, -0.2, 5.0, &xr, &yr);
        assert!(((y1 - y0) / (x1 - x0) - 2.5).abs() < 1e-6);
        assert!((y0 - 2.5 * (x0 + 0.2)).abs() < 1e-6, "through −1/k_max");
        for (x, y) in [(x0, y0), (x1, y1)] {
            assert!(xr.contains(&x) || (x - xr.end).abs() < 1e-12, "x {x} in {xr:?}");
            assert!(y >= yr.start - 1e-12 && y <= yr.end + 1e-12, "y {y} in {yr:?}");
        }
        for (re, wim) in samples(&l) {
            assert!(re - 0.4 * wim + 0.2 > -1e-9, "({re}, {wim}) left of the line");
        }
    }

    #[test]
    fn a_plot_that_never_crosses_has_no_popov_line() {
        let l = Loop::new(10.0, 25.0, 2.0, 2.0).unwrap(); // ok: unit test
        let svg = draw(&l, &l.popov()).unwrap(); // ok: unit test
        assert!(texts(&svg).iter().any(|s| s.contains("never crosses")));
        assert!(!svg.contains("<circle") && !svg.contains("#C0392B"));
    }
}
