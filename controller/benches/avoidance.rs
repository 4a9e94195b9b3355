//! The three-zone perturbation step (goal ≤ 0.5 µs; the paper: < 0.2 ms).
//! Run: `cargo bench -p controller --bench avoidance`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // benchmark code

use controller::Vec3;
use controller::avoidance::{ArmPoints, Avoidance, AvoidanceParams};
use controller::config_control::TaskTarget;
use controller::detection::{Category, Proximity, Zone, Zones};
use controller::kinematics::Segment;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix3;
use std::hint::black_box;

fn prox(zone: Zone, q: Vec3, p: Vec3) -> Proximity {
    Proximity {
        object: 0,
        feature: 0,
        category: Category::ArmVehicle,
        segment: if zone == Zone::Elbow { Segment::Forearm } else { Segment::Tool },
        s: 0.5,
        distance: (q - p).norm() - 0.05,
        p,
        q,
        link_radius: 0.05,
        stand_off: 0.1,
        zone,
    }
}

fn bench(c: &mut Criterion) {
    let pts = ArmPoints {
        s: Vec3::zeros(),
        w: Vec3::new(0.6, 0.0, 0.8),
        t: Vec3::new(0.8, 0.0, 0.7),
        ..ArmPoints::default()
    };
    let zones = Zones {
        tool_tip: Some(prox(Zone::ToolTip, Vec3::new(0.78, 0.0, 0.71), Vec3::new(0.78, 0.1, 0.71))),
        wrist: Some(prox(Zone::Wrist, Vec3::new(0.66, 0.0, 0.77), Vec3::new(0.66, -0.1, 0.77))),
        elbow: Some(prox(Zone::Elbow, Vec3::new(0.3, 0.2, 0.6), Vec3::new(0.3, 0.3, 0.6))),
        ..Zones::default()
    };
    let reference = TaskTarget { position: pts.t, rotation: Matrix3::identity(), phi: 0.4 };
    let mut av = Avoidance::new(AvoidanceParams::default()).unwrap();
    for _ in 0..100 {
        av.step(0.0025, &zones, &pts, &reference);
    }
    c.bench_function("avoidance step, all three zones intruding", |b| {
        b.iter(|| black_box(av.step(0.0025, black_box(&zones), &pts, &reference)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
