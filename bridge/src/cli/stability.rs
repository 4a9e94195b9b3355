//! `bridge stability`: the Popov analysis of the avoidance loop (docs/method.md §7),
//! and its plot in the manner of the paper's Figure 9.

use anyhow::Context;
use clap::Args;
use controller::avoidance::stability::{Loop, Popov, a_from_settling_time};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// `bridge stability`'s options.
#[derive(Debug, Args)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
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
    /// Write the Popov plot (Re W against ω·Im W, with the Popov line): FILE.svg and FILE.png (the extension given is replaced).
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
        write_plot(path, &l, &p)?;
        if !args.json {
            let (svg, png) = (path.with_extension("svg"), path.with_extension("png"));
            println!("plot written to {} and {}", svg.display(), png.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The plot as `path` with extension `.svg` (text as outlines) and `.png`.
fn write_plot(path: &std::path::Path, l: &Loop, p: &Popov) -> anyhow::Result<()> {
    let svg =
        crate::scenario::popov::draw(l, p).map_err(|e| anyhow::anyhow!("drawing the Popov plot: {e}"))?;
    let (outlined, png) = crate::scenario::render::outline_and_raster(&svg)?;
    for (ext, bytes) in [("svg", outlined.as_bytes()), ("png", png.as_slice())] {
        let file = path.with_extension(ext);
        std::fs::write(&file, bytes).with_context(|| format!("writing {}", file.display()))?;
    }
    Ok(())
}
