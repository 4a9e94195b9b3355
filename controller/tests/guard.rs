//! The hard clearance guard alone (`controller::guard`): random scenes,
//! random arm states and random (hostile) steps; the guarded step, sampled
//! densely along its joint path, never comes nearer any obstacle than its
//! floor by parry3d's distances (an independent oracle), and moves no
//! joint further than the step asked for or one step at its speed limit
//! (a step slid along a floor may turn a joint that was not asked to). Plus the swept bound against the real
//! travel of the arm's points, and cases by hand.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is a failed test

mod common;

use controller::detection::{Category, Database, FeatureShape};
use controller::geometry::obb::Obb;
use controller::geometry::sphere::Sphere;
use controller::guard::{Guard, GuardParams};
use controller::kinematics::{Capsule, forward};
use controller::model::ArmModel;
use controller::{JointVector, N_JOINTS, Vec3};
use nalgebra::{Isometry3, Matrix3, Rotation3};
use parry3d_f64::na as pna;
use proptest::prelude::*;
use rand::Rng;

const DT: f64 = 0.0025;

/// How far the oracle's distances and ours may differ (m). parry3d's GJK
/// for capsule–cuboid pairs converges to within a few µm: in one case the
/// upper arm's nearest point (at the fixed shoulder) did not move, our
/// exact distance did not change, and parry's moved by 4.9 µm.
const ORACLE_TOLERANCE: f64 = 2e-5;

fn pp(v: &Vec3) -> pna::Point3<f64> {
    pna::Point3::new(v.x, v.y, v.z)
}

/// An obstacle the oracle can measure.
#[derive(Debug, Clone, Copy)]
enum Shape {
    Ball(Vec3, f64),
    Cuboid(Vec3, Matrix3<f64>, Vec3),
}

/// parry3d's distance from a capsule to a shape (0 when they overlap).
fn oracle(c: &Capsule, s: &Shape) -> f64 {
    let id = pna::Isometry3::identity();
    let cap = parry3d_f64::shape::Capsule::new(pp(&c.a), pp(&c.b), c.radius);
    match s {
        Shape::Ball(x, r) => {
            let pos = pna::Isometry3::translation(x.x, x.y, x.z);
            parry3d_f64::query::distance(&id, &cap, &pos, &parry3d_f64::shape::Ball::new(*r)).unwrap()
        }
        Shape::Cuboid(x, rot, half) => {
            let r = pna::Rotation3::from_matrix_unchecked(pna::Matrix3::from_iterator(rot.iter().copied()));
            let pos = pna::Isometry3::from_parts(
                pna::Translation3::new(x.x, x.y, x.z),
                pna::UnitQuaternion::from_rotation_matrix(&r),
            );
            let cub = parry3d_f64::shape::Cuboid::new(pna::Vector3::new(half.x, half.y, half.z));
            parry3d_f64::query::distance(&id, &cap, &pos, &cub).unwrap()
        }
    }
}

fn capsule_capsule(a: &Capsule, b: &Capsule) -> f64 {
    let id = pna::Isometry3::identity();
    let ca = parry3d_f64::shape::Capsule::new(pp(&a.a), pp(&a.b), a.radius);
    let cb = parry3d_f64::shape::Capsule::new(pp(&b.a), pp(&b.b), b.radius);
    parry3d_f64::query::distance(&id, &ca, &id, &cb).unwrap()
}

struct World {
    db: Database,
    shapes: Vec<Shape>,
    model: ArmModel,
}

/// An arm at the origin and `n` random obstacles near random points of it
/// at `q` (0–30 cm from its surface), stand-off 10 cm.
fn world(model_name: &str, q: &JointVector, n: usize, rng: &mut impl Rng) -> World {
    let model = ArmModel::load(model_name).unwrap();
    let mut db = Database::new(0.1, 0.5, 0.10).unwrap();
    db.add_arm("arm", model.clone(), Isometry3::identity(), *q, None).unwrap();
    let pose = forward(&model, &Isometry3::identity(), q);
    let caps = pose.capsules(&model);
    let mut shapes = Vec::new();
    for i in 0..n {
        let c = caps[rng.random_range(0..3)];
        let on = c.a + (c.b - c.a) * rng.random_range(0.0..1.0);
        let dir =
            Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                .normalize();
        let size = rng.random_range(0.03..0.15);
        let gap = rng.random_range(0.0..0.30);
        let center = on + dir * (c.radius + gap + size);
        let (shape, feature) = if rng.random_bool(0.5) {
            (Shape::Ball(center, size), FeatureShape::Sphere(Sphere { center, radius: size }))
        } else {
            let rot = Rotation3::from_euler_angles(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            )
            .into_inner();
            let half = Vec3::new(size, rng.random_range(0.02..0.2), rng.random_range(0.02..0.2));
            (Shape::Cuboid(center, rot, half), FeatureShape::Box(Obb { center, rotation: rot, half }))
        };
        db.add_object(&format!("o{i}"), Category::ArmVehicle, None, vec![feature]).unwrap();
        shapes.push(shape);
    }
    db.build_lists();
    World { db, shapes, model }
}

/// The least margin (oracle distance − floor) over every obstacle and the
/// self pair, at `q`.
fn oracle_margin(w: &World, guard: &Guard, q: &JointVector) -> f64 {
    let pose = forward(&w.model, &Isometry3::identity(), q);
    let caps = pose.capsules(&w.model);
    let mut least = f64::INFINITY;
    for (i, s) in w.shapes.iter().enumerate() {
        // Object 0 is the arm's own links; obstacles follow.
        let floor = guard.floor(i + 1);
        for c in &caps {
            least = least.min(oracle(c, s) - floor);
        }
    }
    least.min(capsule_capsule(&caps[2], &caps[0]) - guard.floor(0))
}

/// Along the joint path from `a` to `b`, the least oracle margin (200 samples).
fn path_margin(w: &World, guard: &Guard, a: &JointVector, b: &JointVector) -> f64 {
    (0..=200)
        .map(|i| oracle_margin(w, guard, &(a + (b - a) * (i as f64 / 200.0))))
        .fold(f64::INFINITY, f64::min)
}

fn clamp_to_limits(m: &ArmModel, q: &JointVector) -> JointVector {
    JointVector::from_fn(|i, _| q[i].clamp(m.q_min[i], m.q_max[i]))
}

/// One random case: its start margin, the guarded path's least margin, and
/// whether the guarded step stayed within the asked one.
fn case(seed: u64, model_name: &str, max_step: f64, fast: bool) -> (f64, f64, bool, f64) {
    let mut rng = common::rng(seed);
    let model = ArmModel::load(model_name).unwrap();
    let q0 = common::random_q(&model, &mut rng, 0.05);
    let w = world(model_name, &q0, rng.random_range(1..5), &mut rng);
    let guard_params = GuardParams { servo_error: 0.0, obstacle_speed: 0.0, ..GuardParams::default() };
    let mut guard = Guard::new(&w.db, 0, None, guard_params).unwrap();
    let dq = JointVector::from_fn(|_, _| rng.random_range(-max_step..max_step));
    let q1 = clamp_to_limits(&model, &(q0 + dq));
    let start = oracle_margin(&w, &guard, &q0);
    // With the detection's nearest distance (the fast path may clear the
    // step without a query), or without.
    let near = fast.then(|| {
        let mut det = controller::detection::Detector::new(&w.db);
        det.detect(&w.db, 0).zones.nearest().map_or(w.db.threshold, |p| p.distance)
    });
    let qg = guard.step(&w.db, &q0, &q1, near, DT);
    // A slid step may move a joint as far as one step at its speed limit.
    let within = (0..N_JOINTS)
        .all(|i| (qg[i] - q0[i]).abs() <= (q1[i] - q0[i]).abs().max(model.v_max[i] * DT) + 1e-12);
    let end = oracle_margin(&w, &guard, &qg);
    (start, path_margin(&w, &guard, &q0, &qg), within, end)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// From a start that keeps the floor, the guarded step's whole path keeps
    /// it; from a start inside the floor, it ends no nearer. Both to 20 µm,
    /// the oracle's precision (`ORACLE_TOLERANCE`).
    /// No joint moved further than asked, or than one step at its speed limit.
    #[test]
    fn a_guarded_step_never_passes_nearer_than_the_floor(
        seed in any::<u64>(),
        big in any::<bool>(),
        fast in any::<bool>(),
        arm in 0usize..3,
    ) {
        let name = ["rrc-k1207i", "iiwa14", "panda"][arm];
        let (start, during, within, end) = case(seed, name, if big { 0.5 } else { 0.02 }, fast);
        prop_assert!(within, "the guarded step is larger than the asked one and one step at the speed limit");
        if start >= 1e-6 {
            prop_assert!(during >= -ORACLE_TOLERANCE, "start margin {start}, least margin on the way {during}");
        } else {
            prop_assert!(end >= start - ORACLE_TOLERANCE, "inside the floor: margin went {start} → {end}");
        }
    }
}

#[test]
fn the_property_test_fails_with_the_guard_off() {
    // The same cases with the guard off must break the floor often, or the
    // property above could not fail.
    let mut broken = 0;
    for seed in 0..200u64 {
        let mut rng = common::rng(seed);
        let model = ArmModel::load("rrc-k1207i").unwrap();
        let q0 = common::random_q(&model, &mut rng, 0.05);
        let w = world("rrc-k1207i", &q0, rng.random_range(1..5), &mut rng);
        let p = GuardParams { enabled: false, ..GuardParams::default() };
        let mut guard = Guard::new(&w.db, 0, None, p).unwrap();
        let dq = JointVector::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let q1 = clamp_to_limits(&model, &(q0 + dq));
        let start = oracle_margin(&w, &guard, &q0);
        let qg = guard.step(&w.db, &q0, &q1, None, DT);
        if start >= 1e-6 && path_margin(&w, &guard, &q0, &qg) < 0.0 {
            broken += 1;
        }
    }
    assert!(broken >= 10, "only {broken} of 200 unguarded steps broke the floor");
}

#[test]
fn the_guard_keeps_most_of_a_step_it_cuts() {
    // Not a hold-everything guard: over cases it cuts, from a start well
    // clear, it should still move.
    let (mut cut, mut moved) = (0, 0);
    for seed in 0..300u64 {
        let mut rng = common::rng(seed);
        let model = ArmModel::load("iiwa14").unwrap();
        let q0 = common::random_q(&model, &mut rng, 0.05);
        let w = world("iiwa14", &q0, 3, &mut rng);
        let mut guard = Guard::new(&w.db, 0, None, GuardParams::default()).unwrap();
        if oracle_margin(&w, &guard, &q0) < 0.02 {
            continue;
        }
        let dq = JointVector::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let q1 = clamp_to_limits(&model, &(q0 + dq));
        guard.step(&w.db, &q0, &q1, None, 0.1);
        if guard.outcome.acted {
            cut += 1;
            moved += usize::from(guard.outcome.scale > 0.0);
        }
    }
    assert!(cut > 10, "only {cut} steps cut");
    assert!(moved * 2 > cut, "{moved} of {cut} cut steps still moved");
}

#[test]
fn the_swept_bound_covers_the_arm_points_real_travel() {
    // δ(p) bounds the path length of S, E, W, T; checked through the guard's
    // chain as a whole: a step through free space toward one obstacle placed
    // exactly at (end clearance − ε) must be refused when ε > 0 is inside
    // the real travel. Here directly: sample the travel of T along random
    // steps and compare with a step the guard allows against a ball placed
    // on the way.
    for seed in 0..200u64 {
        let mut rng = common::rng(seed);
        let model = ArmModel::load("rrc-k1207i").unwrap();
        let q0 = common::random_q(&model, &mut rng, 0.1);
        let dq = JointVector::from_fn(|_, _| rng.random_range(-0.2..0.2));
        let q1 = clamp_to_limits(&model, &(q0 + dq));
        // The tool tip's farthest excursion from its start along the path.
        let t0 = forward(&model, &Isometry3::identity(), &q0).t;
        let mut far = (Vec3::zeros(), 0.0);
        for i in 0..=400 {
            let t = forward(&model, &Isometry3::identity(), &(q0 + (q1 - q0) * (i as f64 / 400.0))).t;
            if (t - t0).norm() > far.1 {
                far = (t, (t - t0).norm());
            }
        }
        if far.1 < 0.05 {
            continue;
        }
        // A ball touching the path's farthest point: the full step must be cut.
        let mut db = Database::new(0.1, 0.5, 0.10).unwrap();
        db.add_arm("arm", model.clone(), Isometry3::identity(), q0, None).unwrap();
        let dir = (far.0 - t0).normalize();
        let ball = Sphere { center: far.0 + dir * (0.02 + model.radii.tool), radius: 0.02 };
        db.add_object("ball", Category::ArmVehicle, None, vec![FeatureShape::Sphere(ball)]).unwrap();
        db.build_lists();
        let w = World { db, shapes: vec![Shape::Ball(ball.center, ball.radius)], model: model.clone() };
        let p = GuardParams { servo_error: 0.0, obstacle_speed: 0.0, ..GuardParams::default() };
        let mut guard = Guard::new(&w.db, 0, None, p).unwrap();
        if oracle_margin(&w, &guard, &q0) < 0.001 {
            continue;
        }
        let qg = guard.step(&w.db, &q0, &q1, None, DT);
        assert!(guard.outcome.acted, "seed {seed}: a step through a ball was not cut");
        assert!(path_margin(&w, &guard, &q0, &qg) >= -ORACLE_TOLERANCE, "seed {seed}");
    }
}

/// The RRC arm upright, a box 30 cm below its tool tip.
fn floor_case() -> (World, JointVector) {
    let model = ArmModel::load("rrc-k1207i").unwrap();
    let base = Isometry3::identity();
    let q = model.home_q;
    let t = forward(&model, &base, &q).t;
    let mut db = Database::new(0.1, 0.4, 0.10).unwrap();
    db.add_arm("arm", model.clone(), base, q, None).unwrap();
    let b = Obb {
        center: Vec3::new(t.x, t.y, t.z - 0.30 - 0.1),
        rotation: Matrix3::identity(),
        half: Vec3::new(0.4, 0.4, 0.1),
    };
    db.add_object("wall", Category::ArmVehicle, None, vec![FeatureShape::Box(b)]).unwrap();
    db.build_lists();
    (World { db, shapes: vec![Shape::Cuboid(b.center, b.rotation, b.half)], model }, q)
}

#[test]
fn far_from_everything_a_step_is_not_touched_and_costs_no_query() {
    let (w, q) = floor_case();
    let mut guard = Guard::new(&w.db, 0, None, GuardParams::default()).unwrap();
    // 0.2 mrad on every joint in 2.5 ms: 0.08 rad/s.
    let q1 = q + JointVector::repeat(0.0002);
    let mut det = controller::detection::Detector::new(&w.db);
    let near = det.detect(&w.db, 0).zones.nearest().map(|p| p.distance);
    assert!(near.is_some_and(|d| d > 0.2), "{near:?}");
    let out = guard.step(&w.db, &q, &q1, Some(near.unwrap_or(w.db.threshold)), DT);
    assert_eq!(out, q1);
    assert!(!guard.outcome.acted);
    assert_eq!(guard.outcome.queries, 0);
}

#[test]
fn the_floor_is_half_the_stand_off_and_no_lower_than_the_minimum() {
    let (w, _) = floor_case();
    let guard = Guard::new(&w.db, 0, None, GuardParams::default()).unwrap();
    assert!((guard.floor(1) - 0.05).abs() < 1e-12);
    let g = Guard::new(&w.db, 0, Some(0.03), GuardParams::default()).unwrap();
    assert!((g.floor(1) - 0.02).abs() < 1e-12, "{}", g.floor(1));
    assert!(
        Guard::new(&w.db, 0, Some(0.015), GuardParams::default()).is_err(),
        "floor 2 cm above d_r 1.5 cm"
    );
    assert!(GuardParams { min_floor: 0.005, ..GuardParams::default() }.validate().is_err());
    assert!(GuardParams { floor_fraction: 1.0, ..GuardParams::default() }.validate().is_err());
    assert!(GuardParams { stop_deceleration: f64::NAN, ..GuardParams::default() }.validate().is_err());
}

#[test]
fn a_hostile_jump_toward_the_box_is_cut_at_the_floor_and_stopping_room_is_kept() {
    // Drive the tool straight down 1 m in joint space at once (as a 1 m
    // increment would), then keep asking: the guard never lets the tool
    // nearer than the floor (5 cm), and the approach slows near it.
    let (w, q0) = floor_case();
    let mut guard =
        Guard::new(&w.db, 0, None, GuardParams { servo_error: 0.0, ..GuardParams::default() }).unwrap();
    let p = controller::config_control::Params::for_model(&w.model);
    let down = controller::config_control::TaskTarget::of(
        &forward(&w.model, &Isometry3::identity(), &q0),
        &w.model.arm_angle_reference,
    );
    let target =
        controller::config_control::TaskTarget { position: down.position - Vec3::new(0.0, 0.0, 1.0), ..down };
    let mut q = q0;
    let mut least = f64::INFINITY;
    let mut speeds = Vec::new();
    for _ in 0..400 {
        let want = controller::config_control::solve(&w.model, &Isometry3::identity(), &q, &target, &p).q;
        let before = oracle_margin(&w, &guard, &q);
        let next = guard.step(&w.db, &q, &want, None, DT);
        least = least.min(path_margin(&w, &guard, &q, &next));
        let after = oracle_margin(&w, &guard, &next);
        speeds.push(((before - after) / DT, after));
        q = next;
    }
    assert!(least >= -ORACLE_TOLERANCE, "least margin {least}");
    let end = oracle_margin(&w, &guard, &q);
    assert!(end < 0.01, "the tool should have come near the floor: margin {end}");
    for (v, m) in speeds {
        assert!(
            v <= (2.0 * guard.params().stop_deceleration * m.max(0.0)).sqrt() + 1e-6,
            "approach {v} m/s at margin {m}"
        );
    }
}

/// An arm at a random pose with one ball placed so that the nearest
/// capsule is `floor + u` from it (a margin of u), the ball square to that
/// capsule at a random point of it; `None` if another capsule or the self
/// pair is nearer than that.
fn at_the_floor(model_name: &str, seed: u64, u: f64) -> Option<(World, JointVector)> {
    let mut rng = common::rng(seed);
    let model = ArmModel::load(model_name).unwrap();
    let q = common::random_q(&model, &mut rng, 0.1);
    let pose = forward(&model, &Isometry3::identity(), &q);
    let caps = pose.capsules(&model);
    let c = caps[rng.random_range(0..3)];
    let axis = (c.b - c.a).normalize();
    let on = c.a + (c.b - c.a) * rng.random_range(0.2..0.8);
    let r = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    let dir = (r - axis * r.dot(&axis)).try_normalize(1e-9)?;
    let size = rng.random_range(0.03..0.15);
    // Stand-off 10 cm: the floor is 5 cm.
    let center = on + dir * (c.radius + 0.05 + u + size);
    let mut db = Database::new(0.1, 0.5, 0.10).unwrap();
    db.add_arm("arm", model.clone(), Isometry3::identity(), q, None).unwrap();
    db.add_object(
        "ball",
        Category::ArmVehicle,
        None,
        vec![FeatureShape::Sphere(Sphere { center, radius: size })],
    )
    .unwrap();
    db.build_lists();
    let w = World { db, shapes: vec![Shape::Ball(center, size)], model };
    let guard = Guard::new(&w.db, 0, None, GuardParams::default()).unwrap();
    let m = oracle_margin(&w, &guard, &q);
    ((m - u).abs() < 1e-6).then_some((w, q))
}

/// The oracle margin's gradient over the joints at `q` (central differences).
fn oracle_gradient(w: &World, guard: &Guard, q: &JointVector) -> JointVector {
    JointVector::from_fn(|j, _| {
        let h = 1e-6;
        let mut a = *q;
        let mut b = *q;
        a[j] += h;
        b[j] -= h;
        (oracle_margin(w, guard, &a) - oracle_margin(w, guard, &b)) / (2.0 * h)
    })
}

/// Issue 28 item 1: the guard never traps the arm. From a state at its
/// floor plus 0–2 mm (at or inside floor + servo error, where only backing
/// out used to be allowed and a slide along the floor shrank to nothing),
/// a step that does not approach the floor to first order — a slide along
/// it, or one away from it, of up to one period at the speed limits — is
/// followed: a slide at least half of it along the asked step, a step away
/// at least 90 % (by the fraction of the asked step it moves along it), and
/// no margin on its path ends below the floor (parry3d's oracle, sampled
/// densely).
fn a_step_along_or_away_from_the_floor(model_name: &str, seed: u64, away: bool) -> Option<(f64, f64, f64)> {
    let mut rng = common::rng(seed ^ 0x5eed);
    let u = rng.random_range(0.0..0.002);
    let (w, q0) = at_the_floor(model_name, seed, u)?;
    let mut guard = Guard::new(&w.db, 0, None, GuardParams::default()).unwrap();
    let g = oracle_gradient(&w, &guard, &q0);
    let v = w.model.v_max * DT;
    let mut dq = JointVector::from_fn(|i, _| rng.random_range(-1.0..1.0) * v[i]);
    // Tangential: the part along g removed; away: a positive part of g added.
    dq -= g * (g.dot(&dq) / g.norm_squared());
    if away {
        dq += g * (rng.random_range(0.2..1.0) * dq.norm() / g.norm());
    }
    let q1 = q0 + dq;
    if (0..N_JOINTS).any(|i| q1[i] < w.model.q_min[i] || q1[i] > w.model.q_max[i]) {
        return None;
    }
    let qg = guard.step(&w.db, &q0, &q1, None, DT);
    assert!(
        (0..N_JOINTS).all(|i| qg[i] >= w.model.q_min[i] && qg[i] <= w.model.q_max[i]),
        "{model_name} seed {seed}: the guarded step left the joint limits"
    );
    let along = (qg - q0).dot(&dq) / dq.norm_squared();
    let during = path_margin(&w, &guard, &q0, &qg);
    Some((u, along, during))
}

#[test]
fn from_the_floor_a_step_along_or_away_from_it_is_followed() {
    let (mut n, mut worst_along, mut worst_during) = (0, f64::INFINITY, f64::INFINITY);
    let mut worst_away = f64::INFINITY;
    for (k, name) in ["rrc-k1207i", "iiwa14", "panda"].iter().enumerate() {
        for seed in 0..150u64 {
            let away = seed % 3 == 0;
            let Some((u, along, during)) =
                a_step_along_or_away_from_the_floor(name, seed * 7 + k as u64, away)
            else {
                continue;
            };
            n += 1;
            worst_during = worst_during.min(during);
            // Away from the floor: followed at 90 % of the asked step in the
            // one cycle (issue 28 asks it within two); along it, at half.
            let (least, worst) = if away { (0.9, &mut worst_away) } else { (0.5, &mut worst_along) };
            *worst = worst.min(along);
            assert!(
                along >= least,
                "{name} seed {seed} (away {away}): from margin {u:.4} m only {along:.3} of the step"
            );
            assert!(
                during >= -ORACLE_TOLERANCE,
                "{name} seed {seed}: from margin {u:.4} m the path went to {during:.6} m"
            );
        }
    }
    eprintln!(
        "{n} cases: least fraction followed {worst_along:.3} along the floor, {worst_away:.3} away from it, least margin on the way {worst_during:.6} m"
    );
    assert!(n >= 200, "only {n} cases could be placed");
}
