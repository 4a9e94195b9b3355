//! What the loop publishes beside its commands: the detection, avoidance
//! and timing reports, and the parameters in force.

use super::{Percentiles, ServoStats};
use crate::cycle::Cycle;
use controller::detection::{Category, Zone};
use hdrhistogram::Histogram;
use standoff_lcm::codec::LcmType;
use standoff_lcm::types::{AvoidanceReport, DetectionReport, LoopTiming, ParameterState, Proximity};

/// The parameters in force (and the verdict on the last command).
pub(super) fn parameter_state(cycle: &Cycle, state: &mut ParameterState, utime: i64) -> Vec<u8> {
    state.utime = utime;
    state.avoidance_enabled = cycle.avoidance().params().enabled;
    state.stand_off = cycle.stand_off();
    state.detection_threshold = cycle.db.threshold;
    state.max_detection_threshold = cycle.max_threshold();
    state.floor = if cycle.guard().params().enabled { cycle.guard().max_floor() } else { 0.0 };
    state.remote_avoidance_off_allowed = cycle.config.allow_remote_avoidance_off;
    state.to_bytes()
}

/// Where the guard holds the arm this cycle (it cut the step, or the step
/// started inside a floor): the part of the arm and the object's name.
pub(crate) fn guard_limit(cycle: &crate::cycle::Cycle) -> Option<(&'static str, &str)> {
    let g = &cycle.outcome.guard;
    if !(g.acted || g.inside) {
        return None;
    }
    let (k, o) = g.limit?;
    let name = cycle.db.objects.get(o).map_or("an obstacle", |x| x.name.as_str());
    Some((controller::guard::PAIR_NAMES.get(k).copied().unwrap_or("arm"), name))
}

fn proximity(db: &controller::detection::Database, p: &controller::detection::Proximity) -> Proximity {
    Proximity {
        object: db.objects.get(p.object).map_or_else(|| "sensor".to_owned(), |o| o.name.clone()),
        category: match p.category {
            Category::ArmArm => Proximity::CATEGORY_ARM_ARM,
            Category::ArmVehicle => Proximity::CATEGORY_ARM_VEHICLE,
            Category::ArmBoundingBox => Proximity::CATEGORY_ARM_BOUNDING_BOX,
            Category::SelfCollision => Proximity::CATEGORY_SELF,
            Category::Sensor => Proximity::CATEGORY_SENSOR,
        },
        zone: match p.zone {
            Zone::ToolTip => Proximity::ZONE_TOOL_TIP,
            Zone::Wrist => Proximity::ZONE_WRIST,
            Zone::Elbow => Proximity::ZONE_ELBOW,
        },
        segment: match p.segment {
            controller::kinematics::Segment::UpperArm => Proximity::SEGMENT_UPPER_ARM,
            controller::kinematics::Segment::Forearm => Proximity::SEGMENT_FOREARM,
            controller::kinematics::Segment::Tool => Proximity::SEGMENT_TOOL,
        },
        s: p.s,
        distance: p.distance,
        p: [p.p.x, p.p.y, p.p.z],
        q: [p.q.x, p.q.y, p.q.z],
        stand_off: p.stand_off,
    }
}

fn task7(t: &controller::config_control::TaskTarget) -> [f64; 7] {
    let rpy = controller::so3::to_rpy(&t.rotation);
    [t.position.x, t.position.y, t.position.z, rpy[0], rpy[1], rpy[2], t.phi]
}

/// The decimated reports, encoded: detection, avoidance, timing (they
/// allocate; they run every `report_every` cycles), stamped `utime`.
pub(super) fn reports(
    cycle: &Cycle,
    stats: &ServoStats,
    h: [&Histogram<u64>; 3],
    utime: i64,
) -> [Vec<u8>; 3] {
    let db = &cycle.db;
    let d = cycle.detection();
    let mut det = DetectionReport {
        utime,
        cycle: stats.cycles as i64,
        within: d.within.iter().map(|p| proximity(db, p)).collect(),
        detection_threshold: db.threshold,
        ..Default::default()
    };
    for (i, z) in [d.zones.tool_tip, d.zones.wrist, d.zones.elbow].iter().enumerate() {
        det.set_zone(i, z.as_ref().map(|p| proximity(db, p)));
    }
    let st = cycle.avoidance().status();
    let a = &db.arms[cycle.config.arm];
    let achieved =
        controller::config_control::TaskTarget::of(&a.pose, &(a.base.rotation * a.model.arm_angle_reference));
    let av = AvoidanceReport {
        utime,
        cycle: stats.cycles as i64,
        enabled: cycle.avoidance().params().enabled,
        applying: st.applying,
        reference: cycle.outcome.reference.as_ref().map_or([0.0; 7], task7),
        commanded: cycle.outcome.commanded.as_ref().map_or([0.0; 7], task7),
        achieved: task7(&achieved),
        intrusion: st.zones.map(|z| if z.intrusion.is_finite() { z.intrusion } else { -1.0 }),
        spring: st.zones.map(|z| z.spring),
        damper: st.zones.map(|z| z.damper),
        guard_enabled: cycle.guard().params().enabled,
        guard_acting: cycle.outcome.guard.acted,
        guard_scale: cycle.outcome.guard.scale,
        guard_margin: if cycle.outcome.guard.margin.is_finite() { cycle.outcome.guard.margin } else { -1.0 },
        guard_cycles: stats.guard_cycles as i64,
        teleop_held: cycle.outcome.leashed,
        guard_link: guard_limit(cycle).map_or_else(String::new, |(l, _)| l.to_owned()),
        guard_object: guard_limit(cycle).map_or_else(String::new, |(_, o)| o.to_owned()),
    };
    let p4 = |h: &Histogram<u64>| {
        let p = pct(h);
        [p.p50, p.p99, p.p999, p.max]
    };
    let timing = LoopTiming {
        utime,
        cycles: stats.cycles as i64,
        missed: stats.missed as i64,
        overruns: stats.overruns as i64,
        compute_us: p4(h[0]),
        response_us: p4(h[1]),
        period_us: p4(h[2]),
        stale: stats.stale as i64,
        old_status: stats.old_status as i64,
        foreign_status: stats.foreign_status as i64,
        not_allowed: stats.not_allowed as i64,
        bad_inputs: (stats.bad_status
            + stats.bad_teleop
            + stats.bad_parameters
            + stats.parameters_refused
            + stats.bad_trajectory
            + stats.trajectories_refused) as i64,
        send_errors: stats.send_errors as i64,
    };
    [det.to_bytes(), av.to_bytes(), timing.to_bytes()]
}

/// Percentiles of one histogram (µs).
pub(super) fn pct(h: &Histogram<u64>) -> Percentiles {
    let us = |ns: u64| ns as f64 / 1e3;
    if h.is_empty() {
        return Percentiles::default();
    }
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
    }
}
