//! `bridge stability`: the Popov analysis of the avoidance loop (docs/method.md §7),
//! and its plot in the manner of the paper's Figure 9.

use anyhow::Context;
use clap::Args;
use controller::avoidance::stability::{Loop, Popov, a_from_settling_time};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// `bridge stability`'s options.
#[derive(Debug, Args)]
pub struct StabilityArgs {
    /// a = 2ξω of the inner loop G(s) = b/(s² + a·s + b) (> 0). Or give --settling-time.
    #[arg(long, allow_hyphen_values = true, required_unless_present = "settling_time")]
    pub a: Option<f64>,
    /// b = ω² of the inner loop (> 0).
    #[arg(long, allow_hyphen_values = true)]
    pub b: f64,
    /// Proportional gain k_p of the outer PI (≥ 0).
    #[arg(long, allow_hyphen_values = true)]
    pub kp: f64,
    /// Integral gain k_i of the outer PI (> 0, 1/s).
    #[arg(long, allow_hyphen_values = true)]
    pub ki: f64,
    /// Estimate a from a measured settling time (s) of the inner loop's step response: a = 10/t_s.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "a")]
    pub settling_time: Option<f64>,
    /// Print JSON: crosses, omega_o, re_w_at_crossing, k_max (null = infinite), gain_range_stable.
    #[arg(long)]
    pub json: bool,
    /// Write the Popov plot (Re W against ω·Im W, with the Popov line) as SVG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Print the Popov analysis (and write the plot when asked).
pub fn run(args: &StabilityArgs) -> anyhow::Result<ExitCode> {
    let a = match (args.a, args.settling_time) {
        (Some(a), _) => a,
        (None, Some(ts)) => a_from_settling_time(ts)?,
        (None, None) => anyhow::bail!("give --a or --settling-time"),
    };
    let l = Loop::new(a, args.b, args.kp, args.ki)?;
    let p = l.popov();
    if args.json {
        let doc = json!({
            "a": a, "b": args.b, "kp": args.kp, "ki": args.ki,
            "crosses": p.crosses,
            "omega_o": p.omega_o,
            "re_w_at_crossing": p.re_w_at_crossing,
            "k_max": p.k_max,
            "gain_range_stable": p.gain_range_stable,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "W(s) = {b}·({kp}·s + {ki}) / (s·(s² + {a}·s + {b}))",
            b = args.b,
            kp = args.kp,
            ki = args.ki
        );
        match (p.omega_o, p.re_w_at_crossing, p.k_max) {
            (Some(w), Some(re), Some(k)) => {
                println!(
                    "case k_i > a·k_p: the Popov plot crosses the real axis at ω_o = {w:.6} rad/s, Re W = {re:.6}"
                );
                println!(
                    "k_max = a/(k_i − a·k_p) = {k:.6}: the loop is absolutely stable for k in (0, {k:.6})"
                );
            }
            _ => println!("case k_i ≤ a·k_p: the Popov plot never crosses the real axis; k_max is infinite"),
        }
        println!(
            "the nonlinear gain's range [0, 1] {}",
            if p.gain_range_stable {
                "lies inside (0, k_max): stable"
            } else {
                "reaches past k_max: NOT guaranteed stable"
            }
        );
    }
    if let Some(path) = &args.plot {
        std::fs::write(path, svg(&l, &p)).with_context(|| format!("writing {}", path.display()))?;
        if !args.json {
            println!("plot written to {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The Popov plot as a self-contained SVG (text as SVG text: no fonts needed to write it).
fn svg(l: &Loop, p: &Popov) -> String {
    // Sample ω log-spaced over 6 decades around the inner loop's corner.
    let w0 = l.b.sqrt();
    let pts: Vec<(f64, f64)> = (0..=600)
        .map(|i| {
            let w = w0 * 10f64.powf(-3.0 + 6.0 * i as f64 / 600.0);
            (l.re_w(w), l.omega_im_w(w))
        })
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let cross = p.k_max.map(|k| -1.0 / k);
    if let Some(c) = cross {
        x0 = x0.min(c);
    }
    x0 = x0.min(0.0);
    x1 = x1.max(0.0);
    y0 = y0.min(0.0);
    y1 = y1.max(0.0);
    let (pad_x, pad_y) = ((x1 - x0) * 0.1 + 1e-9, (y1 - y0) * 0.1 + 1e-9);
    let (x0, x1, y0, y1) = (x0 - pad_x, x1 + pad_x, y0 - pad_y, y1 + pad_y);
    let (w, h, m) = (640.0, 480.0, 60.0);
    let sx = |x: f64| m + (x - x0) / (x1 - x0) * (w - 2.0 * m);
    let sy = |y: f64| h - m - (y - y0) / (y1 - y0) * (h - 2.0 * m);
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="13">"#
    );
    let _ = write!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = write!(
        s,
        r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#888"/>"##,
        sx(x0),
        sy(0.0),
        sx(x1),
        sy(0.0)
    );
    let _ = write!(
        s,
        r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#888"/>"##,
        sx(0.0),
        sy(y0),
        sx(0.0),
        sy(y1)
    );
    let mut d = String::new();
    for (i, (x, y)) in pts.iter().enumerate() {
        let _ = write!(d, "{}{:.2},{:.2} ", if i == 0 { "M" } else { "L" }, sx(*x), sy(*y));
    }
    let _ = write!(s, r##"<path d="{d}" fill="none" stroke="#1f5fbf" stroke-width="2"/>"##);
    if let (Some(c), Some(wo)) = (cross, p.omega_o) {
        // The Popov line through −1/k_max, tangent to the plot at the crossing.
        let hh = wo * 1e-4;
        let (xa, ya) = (l.re_w(wo - hh), l.omega_im_w(wo - hh));
        let (xb, yb) = (l.re_w(wo + hh), l.omega_im_w(wo + hh));
        let slope = (yb - ya) / (xb - xa);
        let ya_line = slope * (x0 - c);
        let yb_line = slope * (x1 - c);
        let _ = write!(
            s,
            r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="#c0392b" stroke-dasharray="6 4"/>"##,
            sx(x0),
            sy(ya_line),
            sx(x1),
            sy(yb_line)
        );
        let _ = write!(s, r##"<circle cx="{}" cy="{}" r="4" fill="#c0392b"/>"##, sx(c), sy(0.0));
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" fill="#c0392b">−1/k_max = {:.4}</text>"##,
            sx(c) + 6.0,
            sy(0.0) - 8.0,
            c
        );
    }
    let title = match p.k_max {
        Some(k) => format!("Popov plot: k_max = {k:.4}"),
        None => "Popov plot: never crosses the real axis (k_max infinite)".to_owned(),
    };
    let _ = write!(s, r#"<text x="{}" y="24" font-size="16">{title}</text>"#, m);
    let _ = write!(s, r#"<text x="{}" y="{}">Re W(jω)</text>"#, w - m - 60.0, h - m + 30.0);
    let _ = write!(s, r#"<text x="12" y="{}">ω·Im W(jω)</text>"#, m - 10.0);
    let _ = write!(
        s,
        r##"<text x="{}" y="{}" fill="#555">a = {}, b = {}, k_p = {}, k_i = {}</text>"##,
        m,
        h - 14.0,
        l.a,
        l.b,
        l.kp,
        l.ki
    );
    s.push_str("</svg>\n");
    s
}
