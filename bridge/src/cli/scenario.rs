//! `bridge scenario`: the paper's simulations and experiments, one command
//! each, with avoidance off and on; a JSON summary held to the paper's
//! figures and plots in the manner of Figures 15–22.

use crate::scenario::{self, Loaded};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// `bridge scenario`'s options.
#[derive(Debug, Args, Clone)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct ScenarioArgs {
    /// A shipped scenario (sim1, sim2, sim3, exp1 … exp6) or `all`.
    pub name: Option<String>,
    /// List the shipped scenarios and exit.
    #[arg(long)]
    pub list: bool,
    /// Run your own scenario file instead (format in the README).
    #[arg(long, conflicts_with = "name")]
    pub file: Option<PathBuf>,
    /// Folder for NAME.json and the plots (SVG and PNG).
    #[arg(long, default_value = "scenario-output")]
    pub out: PathBuf,
    /// Print the JSON summary on stdout instead of the verdicts: one object for one scenario, an array of them for `all`.
    #[arg(long)]
    pub json: bool,
    /// Print the paper-against-ours table (Markdown, as in the README) instead of the verdicts.
    #[arg(long, conflicts_with = "json")]
    pub table: bool,
    /// Skip the plots (JSON only).
    #[arg(long)]
    pub no_plots: bool,
    /// Run through the real loop instead: sim-arm, bridge run and hand-controller as processes over UDP, on the wall clock (arm scenarios; takes the scenario's duration twice).
    #[arg(long)]
    pub realtime: bool,
    /// LCM URL for --realtime (default: LCM_DEFAULT_URL, else the LCM default).
    #[arg(long)]
    pub lcm_url: Option<String>,
    /// The 3-D view of one arm scenario, both runs in one recording
    /// (`avoidance_off/…`, `avoidance_on/…`): `--rerun` or `--rrd FILE`.
    #[command(flatten)]
    pub view: crate::view::ViewArgs,
}

fn verdict(s: &scenario::metrics::Summary) {
    println!("{:<6} {}  {}", s.name, if s.pass { "PASS" } else { "FAIL" }, s.title);
    for c in &s.checks {
        let bound = match (c.min, c.max) {
            (Some(a), Some(b)) => format!("in [{a}, {b}]"),
            (Some(a), None) => format!("≥ {a}"),
            (None, Some(b)) => format!("≤ {b}"),
            (None, None) => String::new(),
        };
        println!(
            "         {} {:?}{}{} = {:.5} {bound}  (avoidance {}; {})",
            if c.pass { "ok  " } else { "FAIL" },
            c.metric,
            c.object.as_ref().map(|o| format!(" {o}")).unwrap_or_default(),
            c.coordinate.map(|i| format!(" [{i}]")).unwrap_or_default(),
            c.value,
            if c.avoidance { "on" } else { "off" },
            c.figure
        );
    }
    if s.guard_cycles != 0 {
        println!("         FAIL the hard guard had to cut {} steps (avoidance on)", s.guard_cycles);
    }
    if s.unit_refusals != [0, 0] {
        println!("         FAIL the arm unit refused {:?} commands (on, off)", s.unit_refusals);
    }
}

/// Run the named scenarios (or all), print the verdicts and write the plots.
pub fn run(args: &ScenarioArgs) -> anyhow::Result<ExitCode> {
    if args.list {
        for (name, _) in scenario::BUILTIN {
            let s = scenario::builtin(name)?;
            println!("{name:<6} {}\n       paper: {}", s.spec.title, s.spec.figure);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let todo: Vec<Loaded> = match (&args.file, args.name.as_deref()) {
        (Some(f), _) => vec![scenario::from_file(f)?],
        (None, Some("all")) => {
            scenario::BUILTIN.iter().map(|(n, _)| scenario::builtin(n)).collect::<Result<_, _>>()?
        }
        (None, Some(n)) => vec![scenario::builtin(n)?],
        (None, None) => anyhow::bail!("name a scenario (see --list), `all`, or --file FILE"),
    };
    let everything = args.file.is_none() && args.name.as_deref() == Some("all");
    let mut summaries = Vec::new();
    for s in &todo {
        let Some((summary, off, on)) = evaluate(args, s, everything)? else { continue };
        if args.no_plots {
            let dir = &args.out;
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let p = dir.join(format!("{}.json", s.spec.name));
            std::fs::write(&p, serde_json::to_string_pretty(&summary)? + "\n")
                .with_context(|| format!("writing {}", p.display()))?;
        } else {
            scenario::write_outputs(s, &summary, &off, &on, &args.out)?;
        }
        if !(args.json || args.table) {
            verdict(&summary);
        }
        summaries.push(summary);
    }
    if args.table {
        print!("{}", scenario::metrics::table(&summaries));
    } else if args.json {
        // One document: the summary of one scenario, an array for `all`.
        let doc = if everything {
            serde_json::to_string_pretty(&summaries)?
        } else {
            summaries.iter().map(serde_json::to_string_pretty).collect::<Result<Vec<_>, _>>()?.join("\n")
        };
        println!("{doc}");
    } else {
        println!("outputs in {}{}", args.out.display(), if args.realtime { " (real-time runs)" } else { "" });
    }
    Ok(if summaries.iter().all(|s| s.pass) { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// One scenario's runs, in process or through the real loop; `None` for a
/// simulation without an arm skipped by `all --realtime`.
fn evaluate(
    args: &ScenarioArgs,
    s: &Loaded,
    everything: bool,
) -> anyhow::Result<Option<(scenario::metrics::Summary, scenario::run::Run, scenario::run::Run)>> {
    if args.view.wanted() {
        anyhow::ensure!(!everything, "--rerun/--rrd: name one scenario, not `all`");
        anyhow::ensure!(
            !args.realtime,
            "--rerun/--rrd: not with --realtime (run `bridge run --rrd FILE` in that loop)"
        );
        anyhow::ensure!(
            s.spec.kind == scenario::spec::Kind::Arm,
            "--rerun/--rrd: {} is a single-coordinate simulation without an arm: nothing to show in 3-D (its plots are in --out)",
            s.spec.name
        );
        let (cycle, _, _) = scenario::run::setup(&s.spec, s.base.as_deref(), true)
            .map_err(|e| anyhow::anyhow!("{}: {e}", s.spec.name))?;
        let view = crate::view::ViewSession::open(&args.view, &cycle.db, &["avoidance_off", "avoidance_on"])?;
        let taps = view.as_ref().map(|v| (v.tap(0, true), v.tap(1, true)));
        let out = scenario::evaluate_viewed(s, taps.as_ref().map(|(a, b)| (a, b)))?;
        drop(taps);
        super::run::finish_view(view)?;
        return Ok(Some(out));
    }
    if !args.realtime {
        return Ok(Some(scenario::evaluate(s)?));
    }
    if s.spec.kind != scenario::spec::Kind::Arm {
        // Sim 1, 2 and 3 have no arm, hence no wire loop: `all
        // --realtime` runs the rest; named alone, they are refused.
        let why =
            format!("{}: no arm, so no real loop to run it through (run it without --realtime)", s.spec.name);
        anyhow::ensure!(everything, "{why}");
        eprintln!("{why}: skipped");
        return Ok(None);
    }
    let url = args
        .lcm_url
        .clone()
        .or_else(|| std::env::var("LCM_DEFAULT_URL").ok())
        .unwrap_or_else(|| standoff_lcm::transport::DEFAULT_URL.to_owned());
    let me = std::env::current_exe()?;
    let bins = me.parent().context("the bridge binary's folder")?;
    for b in ["sim-arm", "hand-controller"] {
        anyhow::ensure!(
            bins.join(b).exists(),
            "--realtime needs {b} next to {} (cargo build --release --workspace --bins)",
            me.display()
        );
    }
    eprintln!(
        "{}: real-time run over {url}, about {:.0} s",
        s.spec.name,
        2.0 * (s.spec.motion_time() + s.spec.settle + 4.0)
    );
    Ok(Some(scenario::evaluate_realtime(s, &url, bins)?))
}
