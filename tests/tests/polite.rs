//! Polite operators (issue 28 item 7): episodes that measure avoidance,
//! not only the floor. The bridge's cycle and the simulated unit in
//! process, seeded. Each episode takes a shipped scene (all five) and one of
//! its arms, a random start clear of every stand-off zone by 2 cm, and an
//! operator who pushes the tool toward the nearest part of a random object
//! (its direction off by up to ±0.3 rad) at 5–25 cm/s for 1–5 s, then slides
//! it sideways for 1 s at the same speed, then lets go. Judged on the unit's
//! joints: the least clearance of any point of the arm against each
//! object's stand-off d_r, the cycles the guard acted, and stalls (the arm
//! held still by the guard over 0.5 s while the operator asks to move).
//!
//! The ordinary suite runs `POLITE_CI` episodes; the full run is
//! `STANDOFF_POLITE=10000 cargo test --release -p standoff-tests --test polite -- --nocapture`.
//! With avoidance off (`STANDOFF_POLITE_NO_AVOIDANCE=1`) the check fails;
//! `STANDOFF_POLITE_ONE_OBJECT=1` runs the same episodes with each zone
//! answering only its nearest obstacle (the paper's), and
//! `STANDOFF_POLITE_PAPER_ELBOW=1` with the elbow zone turning the arm
//! angle alone (the paper's; docs/avoidance.md § The elbow's authority).
//! `POLITE_TRACE=SEED` prints that episode every 0.125 s: the tool, the
//! reference, the command, the least clearance (segment, zone, object)
//! and whether the guard acted.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use bridge::cycle::{Cycle, CycleConfig};
use controller::Vec3;
use controller::detection::Detector;
use controller::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_arm::unit::{ArmUnit, UnitParams};
use standoff_lcm::types::{ServoStatus, TeleopCommand};

const DT: f64 = 0.0025;
const POLITE_CI: u64 = 100;
const SCENES: [&str; 5] = ["rrc-lab", "ranger", "rrc-cell", "iiwa-table", "panda-shelf"];

#[derive(Debug, Default, Clone)]
struct Episode {
    scene: &'static str,
    object: String,
    /// The least clearance against the stand-off over the episode:
    /// min over arm pieces and objects of distance − d_r (m).
    least: f64,
    guard_cycles: u64,
    stalls: u64,
    refusals: u64,
    ran: bool,
    /// Where the least clearance was: the arm segment and its zone, and when.
    at: String,
}

fn episode(seed: u64, avoidance: bool) -> Episode {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let scene = SCENES[(seed % 5) as usize];
    let mut db = Scene::load(scene).unwrap().database;
    // `STANDOFF_POLITE_ONE_OBJECT=1`: each zone answers its nearest
    // obstacle only (the paper's), to measure what corners cost.
    if std::env::var_os("STANDOFF_POLITE_ONE_OBJECT").is_some() {
        db.objects_per_zone = 1;
    }
    let arm = rng.random_range(0..db.arms.len());
    let mut config = CycleConfig { arm, ..CycleConfig::default() };
    config.avoidance.enabled = avoidance;
    // `STANDOFF_POLITE_PAPER_ELBOW=1`: the elbow zone turns the arm angle
    // only (the paper's), to measure what its share of the tool brings.
    if std::env::var_os("STANDOFF_POLITE_PAPER_ELBOW").is_some() {
        config.avoidance.elbow_tool_below = 0.0;
    }
    let mut cycle = Cycle::new(db.clone(), config).unwrap();
    let model = db.arms[arm].model.clone();
    let mut oracle = db;
    let mut det = Detector::new(&oracle);
    // distance − d_r, the least over every pair the detector reports.
    let clearance = |oracle: &controller::detection::Database, det: &mut Detector| {
        det.detect(oracle, arm)
            .within
            .iter()
            .map(|p| p.distance - oracle.objects[p.object].stand_off)
            .fold(f64::INFINITY, f64::min)
    };
    let q0 = standoff_tests::random_start(&mut rng, &model, 0.1, 300, |q| {
        oracle.set_joints(arm, q).unwrap();
        clearance(&oracle, &mut det) > 0.02
    });
    let mut out = Episode { scene, least: f64::INFINITY, ..Episode::default() };
    let Some(q0) = q0 else { return out };
    // The object pushed toward: one of the scene's own (not another arm's),
    // its nearest feature's centre from the tool tip.
    let tip = oracle.arms[arm].pose.t;
    let targets: Vec<usize> =
        (0..oracle.objects.len()).filter(|&o| oracle.objects[o].arm.is_none()).collect();
    if targets.is_empty() {
        return out;
    }
    let o = targets[rng.random_range(0..targets.len())];
    let object = &oracle.objects[o];
    out.object = object.name.clone();
    let centre = oracle.features[object.features.clone()]
        .iter()
        .map(|f| f.center)
        .min_by(|a, b| (a - tip).norm().total_cmp(&(b - tip).norm()))
        .unwrap();
    let toward = (centre - tip).normalize();
    let off = Vec3::from_fn(|_, _| rng.random_range(-0.3..0.3));
    let push = (toward + off - toward * toward.dot(&off)).normalize();
    let side = push.cross(&Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0))).normalize();
    let speed = rng.random_range(0.05..0.25);
    // Long enough to reach the object's nearest part, and to push on it.
    let t_push = rng.random_range(1.0f64..5.0).max(((centre - tip).norm() / speed + 0.5).min(8.0));
    let t_end = t_push + 1.0 + 0.5;
    cycle.db.set_joints(arm, &q0).unwrap();
    let mut unit = ArmUnit::new(model, q0, UnitParams::default());
    out.ran = true;
    let mut status = ServoStatus::default();
    let (mut still_since, mut stalled, mut last_q) = (None::<f64>, false, q0);
    let steps = (t_end / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let dir = if t < t_push {
            Some(push)
        } else if t < t_push + 1.0 {
            Some(side)
        } else {
            None
        };
        if k % 4 == 0 {
            let v = dir.map_or(Vec3::zeros(), |d| d * speed);
            let teleop = TeleopCommand {
                enable: true,
                mode: TeleopCommand::MODE_RATE,
                tool: [v.x, v.y, v.z, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            cycle.on_teleop(&teleop, t).unwrap();
        }
        unit.status((t * 1e6) as i64, k as i64, &mut status);
        let cmd = standoff_tests::answer(&mut cycle, &status, t).unwrap().clone();
        let acted = cycle.outcome.guard.acted;
        out.guard_cycles += u64::from(acted);
        let _ = unit.command(&cmd, DT);
        unit.step(DT);
        // A stall: held by the guard with the operator asking for motion,
        // the arm not moving, for more than 0.5 s.
        let moved = (unit.q - last_q).amax() > 1e-4;
        if moved || !acted || dir.is_none() {
            still_since = None;
            last_q = unit.q;
        } else if t - *still_since.get_or_insert(t) > 0.5 && !stalled {
            stalled = true;
            out.stalls += 1;
        }
        if moved {
            stalled = false;
        }
        oracle.set_joints(arm, &unit.q).unwrap();
        if std::env::var("POLITE_TRACE").ok().and_then(|v| v.parse::<u64>().ok()) == Some(seed)
            && avoidance
            && k % 50 == 0
        {
            let w = det
                .detect(&oracle, arm)
                .within
                .iter()
                .map(|p| (p.distance - p.stand_off, p.segment, p.zone, p.object))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let r = cycle.outcome.reference.map(|r| r.position);
            let c = cycle.outcome.commanded.map(|r| r.position);
            let st = cycle.avoidance().status();
            let ez = &st.zones[2];
            let ca = &cycle.db.arms[arm];
            let pts = controller::avoidance::ArmPoints::with_reference(
                &ca.pose,
                ca.base.rotation * ca.model.arm_angle_reference,
            );
            let ap = cycle.avoidance().params();
            let share = cycle.detection().zones.elbow.and_then(|p| {
                controller::avoidance::elbow_share(&pts, &p, ap.elbow_tool_below, ap.min_lever)
                    .map(|s| (p.segment, p.s, s.alpha, s.b.norm(), s.w))
            });
            eprintln!("    share {share:.3?}");
            eprintln!(
                "t {t:.2} tip {:.3?} ref {:.3?} cmd {:.3?} least {w:.3?} guard {acted} leashed {}; elbow e {:.3} spring {:.3} φ_f {:.3} x_f {:.3?}",
                oracle.arms[arm].pose.t,
                r,
                c,
                cycle.outcome.leashed,
                ez.intrusion,
                ez.spring,
                st.perturbation.arm_angle,
                st.perturbation.position
            );
        }
        if let Some(p) = det
            .detect(&oracle, arm)
            .within
            .iter()
            .min_by(|a, b| (a.distance - a.stand_off).total_cmp(&(b.distance - b.stand_off)))
            && p.distance - p.stand_off < out.least
        {
            out.least = p.distance - p.stand_off;
            out.at = format!(
                "{:?} in the {:?} zone at t = {t:.2} s (push until {t_push:.2} s)",
                p.segment, p.zone
            );
        }
    }
    out.refusals = unit.counts.refused;
    out
}

#[test]
fn polite_pushes_into_every_shipped_scene_measured_against_the_stand_off() {
    let n = std::env::var("STANDOFF_POLITE").ok().and_then(|s| s.parse().ok()).unwrap_or(POLITE_CI);
    // The seeds again with avoidance off (`STANDOFF_POLITE_NO_AVOIDANCE=1`:
    // also with it "on", to see this test fail).
    let planted_out = std::env::var_os("STANDOFF_POLITE_NO_AVOIDANCE").is_some();
    let mut eps = Vec::new();
    for seed in 0..n {
        let on = episode(seed, !planted_out);
        if on.ran {
            eps.push((seed, on, episode(seed, false)));
        }
    }
    eps.sort_by(|a, b| a.1.least.total_cmp(&b.1.least));
    let ran = eps.len();
    // Engaged: without avoidance the push takes the arm 1 cm into a stand-off.
    let engaged: Vec<_> = eps.iter().filter(|(_, _, off)| off.least < -0.01).collect();
    let kept = engaged.iter().filter(|(_, on, _)| on.least >= -0.01).count();
    let guarded = eps.iter().filter(|(_, on, _)| on.guard_cycles > 0).count();
    let guard: u64 = eps.iter().map(|(_, on, _)| on.guard_cycles).sum();
    let stalls: u64 = eps.iter().map(|(_, on, _)| on.stalls).sum();
    let refusals: u64 = eps.iter().map(|(_, on, off)| on.refusals + off.refusals).sum();
    let worst = eps.first().map_or(f64::NAN, |(_, e, _)| e.least);
    eprintln!(
        "{ran} polite episodes of {n}: {} engaged (1 cm into a stand-off without avoidance); avoidance kept ≥ d_r − 1 cm in {kept} of them; \
         worst clearance against d_r {:+.2} cm; the guard acted in {guarded} episodes ({guard} cycles); stalls {stalls}; refusals {refusals}",
        engaged.len(),
        worst * 100.0,
    );
    for (s, e, off) in eps.iter().take(8) {
        eprintln!(
            "  seed {s}: {} toward {}: {:+.2} cm ({:+.2} without avoidance), guard {} cycles, stalls {}; {}",
            e.scene,
            e.object,
            e.least * 100.0,
            off.least * 100.0,
            e.guard_cycles,
            e.stalls,
            e.at
        );
    }
    assert!(ran * 2 > n as usize, "too few clear starts: {ran} of {n}");
    assert!(
        engaged.len() * 4 >= ran,
        "only {} of {ran} pushes reached a stand-off: the episodes test little",
        engaged.len()
    );
    assert_eq!(refusals, 0);
    // The floor (half the stand-off) is never broken, avoidance or not.
    for (seed, on, off) in &eps {
        for e in [on, off] {
            assert!(
                e.least >= -0.05 - 0.002,
                "seed {seed}: {} cm against d_r, below the floor",
                e.least * 100.0
            );
        }
    }
    // What avoidance achieves today, held as a floor of its own so that a
    // loss shows: three quarters of the engaged pushes kept within 1 cm of
    // the stand-off (89 % over 1 000 seeds, 87 % over the suite's 100; 54 %
    // there with the paper's elbow zone, `STANDOFF_POLITE_PAPER_ELBOW=1`;
    // none with avoidance planted out). The goal (issue 28 item 7) is every
    // one, with no guard cycle and no stall: not met.
    assert!(
        kept * 4 >= engaged.len() * 3,
        "avoidance kept the stand-off in only {kept} of {} engaged pushes",
        engaged.len()
    );
}
