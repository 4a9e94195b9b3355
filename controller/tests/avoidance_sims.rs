//! The paper's Simulations 1 and 2 (docs/method.md §9) through the closed-loop
//! harness, the reset rule's continuity, and an empirical check of the
//! Popov result.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use controller::Vec3;
use controller::avoidance::sim::{AxisPlant, Sim1, Sim2, Sim3, Trace};
use controller::avoidance::stability::Loop;
use controller::avoidance::{ArmPoints, Avoidance, AvoidanceParams, Gains};
use controller::config_control::TaskTarget;
use controller::detection::{Category, Proximity, Zone, Zones};
use controller::kinematics::Segment;
use nalgebra::Matrix3;

fn at(tr: &Trace, t: f64) -> usize {
    tr.t.iter().position(|x| *x >= t).unwrap_or(tr.t.len() - 1)
}

#[test]
fn sim1_tool_at_the_bounding_box_wall() {
    let s = Sim1::default();
    assert!((s.stand_off() + s.link_radius - (1.07 - 0.9965)).abs() < 1e-12);
    let off = s.run(false).unwrap();
    let on = s.run(true).unwrap();
    // Avoidance off: the reference's full 3.15 cm intrusion.
    assert!((off.max_intrusion() - 0.0315).abs() < 2e-4, "off: {}", off.max_intrusion());
    // On: peak < 0.2 cm, settled < 0.1 cm by the end of the hold.
    assert!(on.max_intrusion() < 0.002, "peak {}", on.max_intrusion());
    let hold_end = at(&on, s.reference.hold_end() - 0.01);
    assert!(
        on.intrusion[hold_end] < 0.001 && on.intrusion[hold_end] > 0.0,
        "settled {}",
        on.intrusion[hold_end]
    );
    // The spring part grows while the damper part decays, from the peak to the end of the hold.
    let peak =
        on.intrusion.iter().enumerate().fold((0, f64::MIN), |b, (i, e)| if *e > b.1 { (i, *e) } else { b }).0;
    assert!(on.spring[hold_end] > on.spring[peak] && on.damper[hold_end] < on.damper[peak]);
    assert!(on.spring[hold_end] > 0.025, "the spring part holds the arm out: {}", on.spring[hold_end]);
    // The command never moves more than the rate limit plus the reference's own step.
    let dt = 1.0 / s.rate_hz;
    for i in 1..on.t.len() {
        let step = (on.commanded[i] - on.commanded[i - 1]) - (on.reference[i] - on.reference[i - 1]);
        assert!(step.abs() <= s.params.loops.rate_limit + 1e-12, "jump {step} at t = {}", on.t[i]);
    }
    // After the reference leaves the zone, the command rejoins it.
    let leave = s.reference.leaves(s.boundary_x);
    let late = at(&on, leave + 1.0);
    for i in late..on.t.len() {
        assert!((on.commanded[i] - on.reference[i]).abs() < 1e-9);
    }
    let _ = dt;
}

#[test]
fn sim2_the_elbow_obstacle_limits_the_arm_angle() {
    let s = Sim2::default();
    let off = s.run(false).unwrap();
    let on = s.run(true).unwrap();
    assert!(off.max_intrusion() > 0.05, "the reference must go deep: {}", off.max_intrusion());
    // The paper: max intrusion ≈ 0.28 cm. Ours must not be worse.
    assert!(on.max_intrusion() > 0.0 && on.max_intrusion() < 0.0028, "max intrusion {}", on.max_intrusion());
    // φ is held near the 101.6° boundary.
    let max_phi = on.achieved.iter().fold(f64::MIN, |m, x| m.max(*x));
    assert!(
        max_phi > s.phi_limit && max_phi < s.phi_limit + 0.5f64.to_radians(),
        "max φ {}",
        max_phi.to_degrees()
    );
    // Once the reference leaves the zone, φ rejoins it: the same as with avoidance off.
    let leave = s.reference.leaves(s.phi_limit);
    for i in at(&on, leave + 1.0)..on.t.len() {
        assert!(
            (on.achieved[i] - off.achieved[i]).abs() < 1e-4,
            "t = {}: {} vs {}",
            on.t[i],
            on.achieved[i],
            off.achieved[i]
        );
    }
    // No command step beyond the rate limit (as arc length at the elbow) plus the reference's.
    for i in 1..on.t.len() {
        let step = (on.commanded[i] - on.commanded[i - 1]) - (on.reference[i] - on.reference[i - 1]);
        assert!(step.abs() * s.elbow_radius <= s.params.loops.rate_limit * 1.05, "jump at t = {}", on.t[i]);
    }
}

#[test]
fn sim3_the_wrist_zone_turns_the_tool_about_its_tip_and_stops_the_pitch_at_the_boundary() {
    let s = Sim3::default();
    // The boundary, found independently of the bisection: the bar stands on
    // W's circle (radius L about T) at 50°, so at a pitch Δ short of it the
    // bar projects onto the tool line at L·cos Δ, inside W–T, and lies
    // L·sin Δ from it; the boundary is where L·sin Δ = d_r + link + bar radius.
    let gap = s.stand_off + s.link_radius + s.bar_radius;
    let want = s.bar_angle - (gap / s.tool_length).asin();
    assert!((s.limit() - want).abs() < 1e-9, "{} vs {}", s.limit().to_degrees(), want.to_degrees());
    let (off, on) = (s.run(false).unwrap(), s.run(true).unwrap());
    assert!(off.max_intrusion() > 0.05, "without avoidance: {}", off.max_intrusion());
    assert!(on.max_intrusion() > 0.0 && on.max_intrusion() < 0.002, "with: {}", on.max_intrusion());
    let max_pitch = on.achieved.iter().fold(f64::MIN, |m, x| m.max(*x));
    assert!(
        max_pitch > s.limit() && max_pitch < s.limit() + 0.5f64.to_radians(),
        "max pitch {}° against the boundary {}°",
        max_pitch.to_degrees(),
        s.limit().to_degrees()
    );
    // Fig. 15b's shape: the spring part grows through the hold, the damper part decays.
    let peak = on.intrusion.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |p| p.0);
    let hold_end = on.reference.iter().rposition(|r| *r >= s.reference.peak - 1e-12).unwrap();
    assert!(hold_end > peak, "the peak comes before the hold ends");
    assert!(
        on.spring[hold_end].abs() > on.spring[peak].abs(),
        "spring part {} → {}",
        on.spring[peak],
        on.spring[hold_end]
    );
    assert!(
        on.damper[hold_end].abs() < on.damper[peak].abs(),
        "damper part {} → {}",
        on.damper[peak],
        on.damper[hold_end]
    );
    // Back on the reference once it leaves the zone.
    let last = on.t.len() - 1;
    assert!((on.achieved[last] - on.reference[last]).abs() < 1e-4);
}

fn wall_prox(x: f64, wall: f64, d_r: f64) -> Proximity {
    Proximity {
        object: 0,
        feature: 0,
        category: Category::ArmBoundingBox,
        segment: Segment::Tool,
        s: 1.0,
        distance: wall - x,
        p: Vec3::new(wall, 0.0, 0.0),
        q: Vec3::new(x, 0.0, 0.0),
        link_radius: 0.0,
        stand_off: d_r,
        zone: Zone::ToolTip,
    }
}

#[test]
fn leaving_the_zone_never_jumps_the_command() {
    // The arm held inside, then pulled out suddenly (the obstacle vanishes from
    // the zone): the perturbation ramps down at the rate limit, no jump.
    let params = AvoidanceParams { gains: Gains::uniform(0.2, 30.0), ..AvoidanceParams::default() };
    let mut av = Avoidance::new(params).unwrap();
    let pts = ArmPoints {
        s: Vec3::zeros(),
        w: Vec3::new(0.5, 0.0, 0.0),
        t: Vec3::new(0.9, 0.0, 0.0),
        ..ArmPoints::default()
    };
    let r = TaskTarget { position: Vec3::new(0.95, 0.0, 0.0), rotation: Matrix3::identity(), phi: 0.0 };
    let mut last = r.position;
    let mut max_step = 0.0f64;
    for k in 0..2000 {
        let zones = if k < 1000 {
            Zones { tool_tip: Some(wall_prox(0.95, 1.0, 0.1)), ..Zones::default() }
        } else {
            Zones::default()
        };
        let c = av.step(0.0025, &zones, &pts, &r).unwrap();
        max_step = max_step.max((c.position - last).norm());
        last = c.position;
    }
    assert!(max_step <= params.loops.rate_limit + 1e-15, "{max_step}");
    assert!((last - r.position).norm() < 1e-12, "the command returns to the reference");
}

#[test]
fn non_finite_distances_hold_the_last_perturbation_and_say_so() {
    let mut av = Avoidance::new(AvoidanceParams::default()).unwrap();
    let pts = ArmPoints {
        s: Vec3::zeros(),
        w: Vec3::new(0.5, 0.0, 0.0),
        t: Vec3::new(0.9, 0.0, 0.0),
        ..ArmPoints::default()
    };
    let r = TaskTarget { position: Vec3::new(0.95, 0.0, 0.0), rotation: Matrix3::identity(), phi: 0.0 };
    for _ in 0..200 {
        av.step(0.0025, &Zones { tool_tip: Some(wall_prox(0.95, 1.0, 0.1)), ..Zones::default() }, &pts, &r)
            .unwrap();
    }
    let before = av.status().perturbation;
    let mut bad = wall_prox(0.95, 1.0, 0.1);
    bad.distance = f64::NAN;
    let c = av.step(0.0025, &Zones { tool_tip: Some(bad), ..Zones::default() }, &pts, &r).unwrap();
    assert!(av.status().zones[0].held);
    assert_eq!(av.status().perturbation, before);
    assert!(c.is_finite());
    // A NaN reference: the last finite command is held, never a NaN.
    let mut nan_ref = r;
    nan_ref.position.y = f64::NAN;
    let c2 = av.step(0.0025, &Zones::default(), &pts, &nan_ref).unwrap();
    assert!(c2.is_finite() && av.status().reference_held);
    // Bad gains are refused.
    assert!(
        Avoidance::new(AvoidanceParams {
            gains: Gains::uniform(f64::NAN, 1.0),
            ..AvoidanceParams::default()
        })
        .is_err()
    );
    assert!(
        Avoidance::new(AvoidanceParams { gains: Gains::uniform(-1.0, 1.0), ..AvoidanceParams::default() })
            .is_err()
    );
}

/// The linear loop the Popov analysis is about, with k fixed: the wall at
/// x = 0, the reference 5 cm inside, e = x (intrusion), x_f = k·(k_p e + k_i ∫e),
/// x_c = x_r − x_f through G(s). Returns the last second's peak-to-peak of e.
fn linear_loop_swing(a: f64, b: f64, kp: f64, ki: f64, k: f64) -> f64 {
    let dt = 1e-3;
    let mut plant = AxisPlant::new(a, b, 0.0);
    let mut integral = 0.0;
    let xr = 0.05;
    let n = 40_000;
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for i in 0..n {
        let e = plant.x;
        integral += e * dt;
        let xf = k * (kp * e + ki * integral);
        plant.step(xr - xf, dt);
        if i > n - 1000 {
            lo = lo.min(plant.x);
            hi = hi.max(plant.x);
        }
        if !plant.x.is_finite() || plant.x.abs() > 1e6 {
            return f64::INFINITY;
        }
    }
    hi - lo
}

#[test]
fn popov_stable_gains_settle_and_k_max_below_one_oscillates() {
    // The worked example: k_max = 5. With k = 1 (inside (0, 5)) it settles…
    let ok = Loop::new(10.0, 25.0, 0.0, 2.0).unwrap().popov();
    assert!(ok.gain_range_stable);
    assert!(linear_loop_swing(10.0, 25.0, 0.0, 2.0, 1.0) < 1e-6);
    // …and k just above k_max = 5 does not.
    assert!(linear_loop_swing(10.0, 25.0, 0.0, 2.0, 5.5) > 1e-3);
    // k_i = 15, k_p = 0: k_max = 10/15 < 1, so the nonlinear gain's range is not safe,
    // and at k = 1 the loop oscillates or diverges.
    let bad = Loop::new(10.0, 25.0, 0.0, 15.0).unwrap().popov();
    assert!(!bad.gain_range_stable && bad.k_max.unwrap() < 1.0);
    assert!(linear_loop_swing(10.0, 25.0, 0.0, 15.0, 1.0) > 1e-3);
    // k_p = 2 never crosses: any k settles.
    for k in [0.5, 1.0, 10.0] {
        assert!(linear_loop_swing(10.0, 25.0, 2.0, 2.0, k) < 1e-6, "k = {k}");
    }
    // The Sim 1 controller is inside its Popov bound.
    let s = Sim1::default();
    let p = Loop::new(s.a, s.b, s.params.gains.kp[0], s.params.gains.ki[0]).unwrap().popov();
    assert!(p.gain_range_stable, "{p:?}");
}

/// A wall at `axis` = 0 (the obstacle on its negative side), seen from the
/// tool point `x`: object `object`, P the foot of x on the wall.
fn plane_prox(object: usize, axis: usize, x: Vec3, d_r: f64) -> Proximity {
    let mut p = x;
    p[axis] = 0.0;
    Proximity {
        object,
        feature: object,
        category: Category::ArmVehicle,
        segment: Segment::Tool,
        s: 1.0,
        distance: x[axis],
        p,
        q: x,
        link_radius: 0.0,
        stand_off: d_r,
        zone: Zone::ToolTip,
    }
}

/// The tool point in a corner of two walls (x = 0 and y = 0, stand-off
/// 10 cm), following its command through the simulations' servo (each
/// axis critically damped at 20 rad/s, 400 Hz). The reference runs at
/// 5 cm/s through `path` and is held at its end for 4 s. The zone
/// answers `objects` walls (1: the nearest only, the paper's; 2: both).
/// Returns the deepest intrusion into either wall's stand-off (m).
fn corner_run(objects: usize, path: &[Vec3]) -> f64 {
    let params = AvoidanceParams { gains: Gains::uniform(0.2, 30.0), ..AvoidanceParams::default() };
    let mut av = Avoidance::new(params).unwrap();
    let (dt, d_r, w, v) = (0.0025, 0.10, 20.0, 0.05);
    let (mut x, mut xd) = (path[0], Vec3::zeros());
    let mut reference = path[0];
    let mut leg = 1;
    let mut worst = f64::NEG_INFINITY;
    let mut hold = 0.0;
    while hold < 4.0 {
        match path.get(leg) {
            Some(to) => {
                let d = to - reference;
                if d.norm() <= v * dt {
                    reference = *to;
                    leg += 1;
                } else {
                    reference += d * (v * dt / d.norm());
                }
            }
            None => hold += dt,
        }
        let (a, b) = (plane_prox(0, 0, x, d_r), plane_prox(1, 1, x, d_r));
        let (near, far) = if a.distance <= b.distance { (a, b) } else { (b, a) };
        let mut zones = Zones { tool_tip: Some(near), ..Zones::default() };
        if objects > 1 {
            zones.others[0][0] = Some(far);
        }
        let pts = ArmPoints {
            s: Vec3::new(0.0, 0.0, -0.8),
            w: x + Vec3::new(0.0, 0.0, 0.3),
            t: x,
            ..ArmPoints::default()
        };
        let r = TaskTarget { position: reference, rotation: Matrix3::identity(), phi: 0.0 };
        let c = av.step(dt, &zones, &pts, &r).unwrap();
        let acc = (c.position - x) * (w * w) - xd * (2.0 * w);
        xd += acc * dt;
        x += xd * dt;
        worst = worst.max(d_r - x.x).max(d_r - x.y);
    }
    worst
}

/// docs/avoidance.md § Corners: with one loop per wall the tool is held
/// off both walls of a corner, whether the reference is driven straight
/// into the corner or slides along one wall's stand-off into the other.
/// Answering the nearest wall only (the paper's one obstacle per zone),
/// the same pushes go deep into the stand-off.
#[test]
fn a_push_into_a_corner_is_held_off_both_walls() {
    let diagonal = [Vec3::new(0.25, 0.20, 0.0), Vec3::new(0.0, -0.01, 0.0)];
    // Into the first wall's stand-off by 4 cm, then along it into the second's.
    let slide = [Vec3::new(0.40, 0.15, 0.0), Vec3::new(0.40, 0.06, 0.0), Vec3::new(0.02, 0.06, 0.0)];
    for (name, path) in [("diagonal", &diagonal[..]), ("slide", &slide[..])] {
        let both = corner_run(2, path);
        let one = corner_run(1, path);
        eprintln!("{name}: {:.2} mm with both walls, {:.2} mm with the nearest only", both * 1e3, one * 1e3);
        assert!(both < 0.005, "{name}: {:.2} mm into a stand-off", both * 1e3);
        assert!(one > 0.02, "{name}: the nearest wall alone held it too ({:.2} mm)", one * 1e3);
    }
}
