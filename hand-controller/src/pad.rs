//! Gamepad teleoperation, the pure part: a pad's sticks, triggers and
//! buttons become rates in the 7 task coordinates. The device glue (gilrs)
//! is in the binary behind the `gamepad` feature; this mapping is always
//! built and tested.
//!
//! | control | coordinate |
//! |---|---|
//! | left stick up / down | tool +x / −x |
//! | left stick left / right | tool +y / −y |
//! | right stick up / down | tool +z / −z |
//! | right stick left / right | yaw + / − |
//! | D-pad up / down | pitch + / − |
//! | D-pad left / right | roll + / − |
//! | right trigger / left trigger | arm angle + / − |
//! | right bumper (held) | dead-man |
//! | North / South button | speed up / down |
//!
//! Stick deflections inside the dead zone count as zero, and the rest is
//! rescaled so motion starts smoothly at its edge.

/// A pad's state, each axis in [−1, 1] (sticks: up and left positive),
/// triggers in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PadState {
    /// Left stick, left positive.
    pub left_x: f64,
    /// Left stick, up positive.
    pub left_y: f64,
    /// Right stick, left positive.
    pub right_x: f64,
    /// Right stick, up positive.
    pub right_y: f64,
    /// Left analogue trigger.
    pub left_trigger: f64,
    /// Right analogue trigger.
    pub right_trigger: f64,
    /// D-pad up.
    pub dpad_up: bool,
    /// D-pad down.
    pub dpad_down: bool,
    /// D-pad left.
    pub dpad_left: bool,
    /// D-pad right.
    pub dpad_right: bool,
    /// The dead-man button (right bumper).
    pub dead_man: bool,
}

/// Apply a dead zone `dz` to one axis and rescale the rest to [−1, 1];
/// non-finite input is zero.
pub fn dead_zone(x: f64, dz: f64) -> f64 {
    if !x.is_finite() {
        return 0.0;
    }
    let x = x.clamp(-1.0, 1.0);
    if x.abs() <= dz { 0.0 } else { x.signum() * (x.abs() - dz) / (1.0 - dz) }
}

/// The 7 rates `[vx, vy, vz, wx, wy, wz, φ̇]` of a pad state: linear
/// coordinates at up to `linear` m/s, rotations and the arm angle at up to
/// `angular` rad/s. All zero without the dead-man.
pub fn rates(p: &PadState, linear: f64, angular: f64, dz: f64) -> [f64; 7] {
    if !p.dead_man {
        return [0.0; 7];
    }
    let b = |plus: bool, minus: bool| f64::from(u8::from(plus)) - f64::from(u8::from(minus));
    let trig = dead_zone(p.right_trigger, dz).max(0.0) - dead_zone(p.left_trigger, dz).max(0.0);
    [
        linear * dead_zone(p.left_y, dz),
        linear * dead_zone(p.left_x, dz),
        linear * dead_zone(p.right_y, dz),
        angular * b(p.dpad_left, p.dpad_right),
        angular * b(p.dpad_up, p.dpad_down),
        angular * dead_zone(p.right_x, dz),
        angular * trig,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_moves_without_the_dead_man_or_inside_the_dead_zone() {
        let p = PadState { left_y: 1.0, right_x: -1.0, right_trigger: 1.0, ..Default::default() };
        assert_eq!(rates(&p, 0.05, 0.2, 0.1), [0.0; 7]);
        let p =
            PadState { dead_man: true, left_y: 0.08, right_y: -0.1, left_x: f64::NAN, ..Default::default() };
        assert_eq!(rates(&p, 0.05, 0.2, 0.1), [0.0; 7]);
    }

    #[test]
    fn each_control_drives_its_coordinate_at_full_scale() {
        let base = PadState { dead_man: true, ..Default::default() };
        let cases: [(PadState, usize, f64); 8] = [
            (PadState { left_y: 1.0, ..base }, 0, 0.05),
            (PadState { left_x: -1.0, ..base }, 1, -0.05),
            (PadState { right_y: 1.0, ..base }, 2, 0.05),
            (PadState { dpad_right: true, ..base }, 3, -0.2),
            (PadState { dpad_up: true, ..base }, 4, 0.2),
            (PadState { right_x: 1.0, ..base }, 5, 0.2),
            (PadState { right_trigger: 1.0, ..base }, 6, 0.2),
            (PadState { left_trigger: 1.0, ..base }, 6, -0.2),
        ];
        for (p, axis, want) in cases {
            let r = rates(&p, 0.05, 0.2, 0.1);
            for (i, v) in r.iter().enumerate() {
                let w = if i == axis { want } else { 0.0 };
                assert!((v - w).abs() < 1e-12, "coordinate {i}: {v}, want {w} ({p:?})");
            }
        }
    }

    #[test]
    fn the_dead_zone_edge_is_continuous_and_saturates() {
        assert_eq!(dead_zone(0.1, 0.1), 0.0);
        assert!(dead_zone(0.1001, 0.1) < 1e-3);
        assert!((dead_zone(0.55, 0.1) - 0.5).abs() < 1e-12);
        assert_eq!(dead_zone(3.0, 0.1), 1.0);
        assert_eq!(dead_zone(-3.0, 0.1), -1.0);
    }
}
