//! `bridge detect`: one detection query on a scene, for users checking a
//! scene file or a configuration.

use anyhow::Context;
use clap::Args;
use controller::JointVector;
use controller::detection::{Database, DetectionReport, Detector, Proximity, Zone};
use controller::scene::Scene;
use serde_json::{Value, json};
use standoff_runtime::parse::floats_arg;
use std::process::ExitCode;

/// `bridge detect`'s options.
#[derive(Debug, Args)]
// A negative number is a value (`--size -1` is refused by its range, not
// read as an unknown flag).
#[command(allow_negative_numbers = true)]
pub struct DetectArgs {
    /// Scene: a shipped scene (`rrc-lab`, `rrc-cell`, `ranger`, `iiwa-table`, `panda-shelf`) or a path to a scene TOML file.
    #[arg(long)]
    pub scene: String,
    /// The active arm: its index in the scene (0, 1, …) or its name.
    #[arg(long, default_value = "0")]
    pub arm: String,
    /// The active arm's 7 joint angles (rad); default: the scene's.
    #[arg(long, value_parser = floats_arg::<7>, allow_hyphen_values = true)]
    pub q: Option<[f64; 7]>,
    /// Use the paper's link–face test (distal end point only) instead of the exact distance.
    #[arg(long)]
    pub paper_faces: bool,
    /// Which obstacles each zone sees: `portions` or `paper` (see `bridge run --help`;
    /// default: the scene's).
    #[arg(long, value_parser = super::run::zone_rule_arg)]
    pub zone_rule: Option<controller::detection::ZoneRule>,
    /// Print JSON: `zones` (tool_tip, wrist, elbow: {object, category, distance, p: the nearest point on the obstacle, q: on the arm segment's axis} or null), `zone_obstacles` (per zone, every obstacle it answers, nearest first)
    /// and `within_threshold` (list).
    #[arg(long)]
    pub json: bool,
}

/// Answer one detection query and print it.
pub fn run(args: &DetectArgs) -> anyhow::Result<ExitCode> {
    let scene = Scene::load(&args.scene)?;
    let mut db = scene.database;
    anyhow::ensure!(!db.arms.is_empty(), "scene `{}` has no arms", scene.name);
    let arm = match args.arm.parse::<usize>() {
        Ok(i) if i < db.arms.len() => i,
        Ok(i) => anyhow::bail!("--arm {i}: the scene has {} arms (0..{})", db.arms.len(), db.arms.len() - 1),
        Err(_) => db.arm_index(&args.arm)?,
    };
    if let Some(q) = args.q {
        db.set_joints(arm, &JointVector::from(q)).context("--q")?;
    }
    if args.paper_faces {
        db.face_method = controller::detection::FaceMethod::PaperEndpoint;
    }
    if let Some(r) = args.zone_rule {
        db.set_zone_rule(r);
    }
    let mut detector = Detector::new(&db);
    let report = detector.detect(&db, arm);
    if args.json {
        print_json(&scene.name, &db, arm, report)?;
    } else {
        print_text(&scene.name, &db, arm, report);
    }
    Ok(ExitCode::SUCCESS)
}

/// The name of what a proximity is to.
fn name(db: &Database, p: &Proximity) -> String {
    db.objects.get(p.object).map_or("sensor".to_owned(), |o| o.name.clone())
}

/// `--json`: the zones' nearest and everything within the threshold.
fn print_json(scene: &str, db: &Database, arm: usize, report: &DetectionReport) -> anyhow::Result<()> {
    let entry = |p: &Proximity| -> Value {
        json!({
            "object": name(db, p),
            "category": p.category.name(),
            "distance": p.distance,
            "p": [p.p.x, p.p.y, p.p.z],
            "q": [p.q.x, p.q.y, p.q.z],
            "segment": p.segment.name(),
            "s": p.s,
            "zone": p.zone.name(),
            "stand_off": p.stand_off,
        })
    };
    let zone = |z: Zone| report.zones.get(z).map_or(Value::Null, entry);
    let all = |z: Zone| report.zones.all(z).map(entry).collect::<Vec<_>>();
    let doc = json!({
        "scene": scene,
        "arm": db.arms[arm].name,
        "detection_threshold": db.threshold,
        "zones": { "tool_tip": zone(Zone::ToolTip), "wrist": zone(Zone::Wrist), "elbow": zone(Zone::Elbow) },
        "zone_obstacles": { "tool_tip": all(Zone::ToolTip), "wrist": all(Zone::Wrist), "elbow": all(Zone::Elbow) },
        "within_threshold": report.within.iter().map(entry).collect::<Vec<_>>(),
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}

/// The plain report.
fn print_text(scene: &str, db: &Database, arm: usize, report: &DetectionReport) {
    let name = |p: &Proximity| name(db, p);
    println!(
        "scene {} — arm {} — detection threshold {:.1} cm, D = {:.1} cm",
        scene,
        db.arms[arm].name,
        db.threshold * 100.0,
        db.tool_zone * 100.0
    );
    for z in Zone::ALL {
        match report.zones.get(z) {
            Some(p) => println!(
                "{:>8}: {:<22} {:<26} {:7.2} cm  (on {} at s = {:.2}; P = [{:.3}, {:.3}, {:.3}] m)",
                z.name(),
                name(p),
                p.category.name(),
                p.distance * 100.0,
                p.segment.name(),
                p.s,
                p.p.x,
                p.p.y,
                p.p.z
            ),
            None => println!("{:>8}: clear", z.name()),
        }
        // The zone's other obstacles (a corner: docs/avoidance.md § Corners).
        for p in report.zones.all(z).skip(1) {
            println!(
                "{:>8}  also {:<17} {:<26} {:7.2} cm  (on {} at s = {:.2})",
                "",
                name(p),
                p.category.name(),
                p.distance * 100.0,
                p.segment.name(),
                p.s
            );
        }
    }
    println!("within the threshold: {}", report.within.len());
    for p in &report.within {
        println!(
            "  {:<22} {:7.2} cm  ({}, {})",
            name(p),
            p.distance * 100.0,
            p.zone.name(),
            p.category.name()
        );
    }
}
