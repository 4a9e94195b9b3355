//! The hard clearance guard's cost per cycle (goal ≤ 2 µs on the shipped
//! scenes): far from everything (the query-free fast path), near an
//! obstacle with the step passing (margins at the end of the step; the
//! start's are cached from the last cycle), and cut (bisection).
//! Run: `cargo bench -p controller --bench guard`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use controller::config_control::{Params, TaskTarget, solve};
use controller::detection::Detector;
use controller::guard::{Guard, GuardParams};
use controller::kinematics::forward;
use controller::scene::Scene;
use controller::{JointVector, Vec3};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// arm0 of the RRC lab with its tool tip at `p` (the tool along +x).
fn at(p: Vec3) -> (controller::detection::Database, JointVector) {
    let mut db = Scene::load("rrc-lab").unwrap().database;
    let a = &db.arms[0];
    let v = a.base.rotation * a.model.arm_angle_reference;
    let home = forward(&a.model, &a.base, &a.model.home_q);
    let target = TaskTarget {
        position: p,
        rotation: *nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), (-20.0f64).to_radians()).matrix(),
        phi: home.arm_angle(&v).phi,
    };
    let q = solve(
        &a.model,
        &a.base,
        &a.model.home_q,
        &target,
        &Params { max_iterations: 3000, reference: v, ..Params::for_model(&a.model) },
    )
    .q;
    db.set_joints(0, &q).unwrap();
    (db, q)
}

/// The nearest distance detection finds with the arm as `db` holds it.
fn nearest(db: &controller::detection::Database) -> f64 {
    let mut det = Detector::new(db);
    det.detect(db, 0).zones.nearest().map_or(db.threshold, |p| p.distance)
}

fn bench(c: &mut Criterion) {
    let step = JointVector::from_column_slice(&[0.0005, 0.0003, -0.0004, 0.0005, 0.0002, -0.0003, 0.0004]);
    // Far: the window's centre. Near: the tool moved toward the right bar
    // until the nearest obstacle is 8 cm away (floor 5 cm).
    let far = at(Vec3::new(1.15, 0.0, 1.30));
    let mut near = far.clone();
    for k in 0..200 {
        let p = at(Vec3::new(1.15, 0.001 * f64::from(k), 1.30));
        if nearest(&p.0) < 0.08 {
            near = p;
            break;
        }
    }
    for (name, (db, q)) in
        [("guard: window centre, a 0.5 mrad step", far), ("guard: 8 cm from the bar, the step passes", near)]
    {
        let d = nearest(&db);
        let mut g = Guard::new(&db, 0, None, GuardParams::default()).unwrap();
        let q1 = q + step;
        g.step(&db, &q, &q1, Some(d), 0.0025);
        eprintln!("{name}: nearest {d:.4} m, {:?}", g.outcome);
        c.bench_function(name, |b| b.iter(|| black_box(g.step(&db, black_box(&q), &q1, Some(d), 0.0025))));
    }
    // Near, as in the loop: each step starts where the last one ended, so
    // the start's margins come from the cache (one query a step).
    {
        let (db, q) = at(Vec3::new(1.15, 0.0, 1.30));
        let mut near_db = db.clone();
        let mut qn = q;
        for k in 0..200 {
            let p = at(Vec3::new(1.15, 0.001 * f64::from(k), 1.30));
            if nearest(&p.0) < 0.08 {
                near_db = p.0;
                qn = p.1;
                break;
            }
        }
        let d = nearest(&near_db);
        let mut g = Guard::new(&near_db, 0, None, GuardParams::default()).unwrap();
        let (a, b) = (qn + step, qn);
        g.step(&near_db, &b, &a, Some(d), 0.0025);
        let mut flip = false;
        c.bench_function("guard: 8 cm from the bar, 0.5 mrad steps back and forth (start cached)", |bch| {
            bch.iter(|| {
                flip = !flip;
                let (from, to) = if flip { (&a, &b) } else { (&b, &a) };
                black_box(g.step(&near_db, black_box(from), to, Some(d), 0.0025))
            })
        });
        eprintln!("cached: {:?}", g.outcome);
    }
    // Cut: at the floor plus 2 mm, a 3 mm step of the tool into it.
    let mut cut = at(Vec3::new(1.15, 0.0, 1.30));
    for k in 0..250 {
        let p = at(Vec3::new(1.15, 0.001 * f64::from(k), 1.30));
        if nearest(&p.0) < 0.052 {
            cut = p;
            break;
        }
    }
    let (db, q) = cut;
    let a = &db.arms[0];
    let toward = {
        let j = forward(&a.model, &a.base, &q).pose_jacobian();
        let jv = j.fixed_rows::<3>(0).into_owned();
        let pinv = jv.transpose() * (jv * jv.transpose()).try_inverse().unwrap();
        pinv * Vec3::new(0.0, 0.003, 0.0)
    };
    let d = nearest(&db);
    let mut g = Guard::new(&db, 0, None, GuardParams::default()).unwrap();
    let q1 = q + toward;
    g.step(&db, &q, &q1, Some(d), 0.0025);
    eprintln!("cut: nearest {d:.4} m, {:?}", g.outcome);
    c.bench_function("guard: 2 mm above the floor, a 3 mm step into it (cut)", |b| {
        b.iter(|| {
            g.reset();
            black_box(g.step(&db, black_box(&q), &q1, Some(d), 0.0025))
        })
    });
    // Slid: the same place, a step of 2 mm into the bar and 2 mm along it:
    // the part into it is taken out, the part along it kept.
    let pinv = {
        let j = forward(&a.model, &a.base, &q).pose_jacobian();
        let jv = j.fixed_rows::<3>(0).into_owned();
        jv.transpose() * (jv * jv.transpose()).try_inverse().unwrap()
    };
    let q2 = q + pinv * Vec3::new(0.0, 0.002, 0.002);
    g.reset();
    g.step(&db, &q, &q2, Some(d), 0.0025);
    eprintln!("slid: {:?}", g.outcome);
    c.bench_function("guard: 2 mm above the floor, 2 mm into it and 2 mm along it (slid)", |b| {
        b.iter(|| {
            g.reset();
            black_box(g.step(&db, black_box(&q), &q2, Some(d), 0.0025))
        })
    });
    // The last check (Cycle::answer): from the measured joints of an arm
    // lagging its command by 10 periods of 0.5 mrad per joint, 2 mm above
    // the floor, the command's margins cached (as in the loop).
    let lagging = q + step * 10.0;
    g.reset();
    let passed = g.step(&db, &q, &lagging, Some(d), 0.025);
    eprintln!("last check: {:?}, clear {}", g.outcome, g.clear_path(&db, &q, &passed, Some(d)));
    c.bench_function("guard: the last check, from an arm 10 periods behind, 2 mm above the floor", |b| {
        b.iter(|| black_box(g.clear_path(&db, black_box(&q), &passed, Some(d))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
