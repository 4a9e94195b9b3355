//! Keyboard teleoperation, pure: keys become [`Action`]s, and [`KeyTeleop`]
//! turns the actions and the time into teleop commands (rates in the 7 task
//! coordinates) and parameter requests. No terminal here, so all of it is
//! tested without one.
//!
//! ## Keys (in the manner of `teleop_twist_keyboard`)
//! | keys | motion |
//! |---|---|
//! | `w` `s` | tool +x / −x |
//! | `a` `d` | tool +y / −y |
//! | `r` `f` | tool +z / −z |
//! | `i` `k` | roll + / − (about world x) |
//! | `j` `l` | pitch + / − (about world y) |
//! | `u` `o` | yaw + / − (about world z) |
//! | `q` `e` | arm angle + / − (elbow self-motion) |
//! | `space` | dead-man: enable / disable motion |
//! | `x` | stop (zero rates, stays enabled) |
//! | `+` `-` | speed up / down (×1.25) |
//! | `[` `]` | stand-off d_r −/+ 1 cm |
//! | `{` `}` | detection threshold −/+ 1 cm |
//! | `v` | avoidance on / off |
//! | `Esc`, `Ctrl-C` | quit (releases the dead-man first) |
//! | `Ctrl-L` | redraw the panel |
//!
//! A terminal reports key presses and their auto-repeat, not (mostly) key
//! releases: a motion key moves for `hold` seconds after its last press or
//! repeat (long enough to bridge the repeat delay), then stops; another
//! motion key replaces it; `x` stops at once. Where the terminal does report
//! releases, a release stops at once.

use standoff_lcm::types::{ParameterCommand, ParameterState, TeleopCommand};

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Move along task coordinate `axis` (0–6) in direction `sign` (±1).
    Move {
        /// The task coordinate: x, y, z, roll, pitch, yaw, arm angle.
        axis: usize,
        /// +1 or −1.
        sign: f64,
    },
    /// Stop the motion at once.
    Stop,
    /// Press or release the dead-man.
    ToggleEnable,
    /// Speed up by a quarter.
    Faster,
    /// Slow down by a fifth.
    Slower,
    /// Change the stand-off by this much (m).
    StandOff(f64),
    /// Change the detection threshold by this much (m).
    Threshold(f64),
    /// Ask the bridge to turn avoidance off or on.
    ToggleAvoidance,
    /// Leave (releasing the dead-man).
    Quit,
}

/// The key map (see the module docs).
pub fn action(key: char) -> Option<Action> {
    let mv = |axis, sign| Some(Action::Move { axis, sign });
    match key {
        'w' => mv(0, 1.0),
        's' => mv(0, -1.0),
        'a' => mv(1, 1.0),
        'd' => mv(1, -1.0),
        'r' => mv(2, 1.0),
        'f' => mv(2, -1.0),
        'i' => mv(3, 1.0),
        'k' => mv(3, -1.0),
        'j' => mv(4, 1.0),
        'l' => mv(4, -1.0),
        'u' => mv(5, 1.0),
        'o' => mv(5, -1.0),
        'q' => mv(6, 1.0),
        'e' => mv(6, -1.0),
        ' ' => Some(Action::ToggleEnable),
        'x' => Some(Action::Stop),
        '+' | '=' => Some(Action::Faster),
        '-' | '_' => Some(Action::Slower),
        '[' => Some(Action::StandOff(-0.01)),
        ']' => Some(Action::StandOff(0.01)),
        '{' => Some(Action::Threshold(-0.01)),
        '}' => Some(Action::Threshold(0.01)),
        'v' => Some(Action::ToggleAvoidance),
        _ => None,
    }
}

/// Names of the 7 task coordinates, for displays.
pub const AXES: [&str; 7] = ["x", "y", "z", "roll", "pitch", "yaw", "arm angle"];

/// Keyboard teleoperation state.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyTeleop {
    /// Linear speed (m/s) and angular speed (rad/s) of a motion key.
    pub linear: f64,
    /// The angular speed (rad/s).
    pub angular: f64,
    /// Seconds a motion lasts after its key's last press or repeat.
    pub hold: f64,
    /// Whether the dead-man is pressed.
    pub enabled: bool,
    /// The motion in progress: axis, sign, time of the last press.
    motion: Option<(usize, f64, f64)>,
    sequence: i64,
    parameter_sequence: i64,
}

/// Speeds are kept within these bounds (m/s; rad/s is 4× that).
pub const MIN_LINEAR: f64 = 0.005;
/// The fastest a motion key moves the tool (m/s).
pub const MAX_LINEAR: f64 = 0.2;

/// What an action led to, beyond the teleop state.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Nothing beyond the teleop state.
    None,
    /// Send this parameter command to the bridge.
    Parameters(ParameterCommand),
    /// A parameter key before the bridge said what is in force.
    NoParameterState,
    /// The operator quits.
    Quit,
}

impl KeyTeleop {
    /// Released, at `linear` m/s (clamped to the bounds), motions lasting `hold` s.
    pub fn new(linear: f64, hold: f64) -> Self {
        let linear = linear.clamp(MIN_LINEAR, MAX_LINEAR);
        KeyTeleop {
            linear,
            angular: 4.0 * linear,
            hold,
            enabled: false,
            motion: None,
            sequence: 0,
            parameter_sequence: 0,
        }
    }

    /// The motion in progress at `t`, if any: (axis, sign).
    pub fn motion(&self, t: f64) -> Option<(usize, f64)> {
        self.motion.filter(|&(_, _, at)| t - at <= self.hold).map(|(a, s, _)| (a, s))
    }

    /// A key was released (terminals that report it): stop that motion.
    pub fn release(&mut self, key: char) {
        if let (Some(Action::Move { axis, sign }), Some((a, s, _))) = (action(key), self.motion)
            && a == axis
            && s == sign
        {
            self.motion = None;
        }
    }

    /// Apply an action at time `t`; `state` is the bridge's last parameter
    /// state (needed to turn "+1 cm" into a value).
    pub fn apply(&mut self, a: Action, t: f64, state: Option<&ParameterState>) -> Effect {
        match a {
            Action::Move { axis, sign } => self.motion = Some((axis, sign, t)),
            Action::Stop => self.motion = None,
            Action::ToggleEnable => {
                self.enabled = !self.enabled;
                self.motion = None;
            }
            Action::Faster | Action::Slower => {
                let f = if a == Action::Faster { 1.25 } else { 0.8 };
                self.linear = (self.linear * f).clamp(MIN_LINEAR, MAX_LINEAR);
                self.angular = 4.0 * self.linear;
            }
            Action::StandOff(_) | Action::Threshold(_) | Action::ToggleAvoidance => {
                let Some(s) = state else { return Effect::NoParameterState };
                self.parameter_sequence += 1;
                let mut c = ParameterCommand { sequence: self.parameter_sequence, ..Default::default() };
                // Centimetre steps land on whole centimetres.
                let step = |x: f64, d: f64| ((x + d) * 100.0).round() / 100.0;
                match a {
                    Action::StandOff(d) => {
                        c.set = ParameterCommand::SET_STAND_OFF;
                        c.stand_off = step(s.stand_off, d);
                    }
                    Action::Threshold(d) => {
                        c.set = ParameterCommand::SET_THRESHOLD;
                        c.detection_threshold = step(s.detection_threshold, d);
                    }
                    _ => {
                        c.set = ParameterCommand::SET_AVOIDANCE;
                        c.avoidance_enabled = !s.avoidance_enabled;
                    }
                }
                return Effect::Parameters(c);
            }
            Action::Quit => {
                self.enabled = false;
                self.motion = None;
                return Effect::Quit;
            }
        }
        Effect::None
    }

    /// The teleop command to publish at `t` (rates; zero when no motion).
    pub fn command(&mut self, t: f64, utime: i64) -> TeleopCommand {
        self.sequence += 1;
        let mut c = TeleopCommand {
            utime,
            sequence: self.sequence,
            enable: self.enabled,
            mode: TeleopCommand::MODE_RATE,
            ..Default::default()
        };
        if let (true, Some((axis, sign))) = (self.enabled, self.motion(t)) {
            let v = if axis < 3 { self.linear } else { self.angular } * sign;
            if axis < 6 {
                c.tool[axis] = v;
            } else {
                c.arm_angle = v;
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // ok: unit test
    use super::*;

    fn state() -> ParameterState {
        ParameterState {
            avoidance_enabled: true,
            stand_off: 0.10,
            detection_threshold: 0.30,
            max_detection_threshold: 0.40,
            ..Default::default()
        }
    }

    #[test]
    fn every_motion_key_moves_one_coordinate_and_opposite_keys_oppose() {
        let pairs = [('w', 's'), ('a', 'd'), ('r', 'f'), ('i', 'k'), ('j', 'l'), ('u', 'o'), ('q', 'e')];
        for (axis, (plus, minus)) in pairs.into_iter().enumerate() {
            let mut k = KeyTeleop::new(0.05, 0.5);
            k.apply(Action::ToggleEnable, 0.0, None);
            let rate = |k: &mut KeyTeleop, key| {
                k.apply(action(key).unwrap(), 1.0, None); // ok: unit test
                let c = k.command(1.0, 0);
                let mut v = [0.0; 7];
                v[..6].copy_from_slice(&c.tool);
                v[6] = c.arm_angle;
                v
            };
            let p = rate(&mut k, plus);
            let m = rate(&mut k, minus);
            let speed = if axis < 3 { 0.05 } else { 0.2 };
            for i in 0..7 {
                let want = if i == axis { speed } else { 0.0 };
                assert_eq!(p[i], want, "{plus}: coordinate {i}");
                assert_eq!(m[i], -want, "{minus}: coordinate {i}");
            }
        }
    }

    #[test]
    fn motion_needs_the_dead_man_and_stops_after_the_hold_or_on_x() {
        let mut k = KeyTeleop::new(0.05, 0.5);
        k.apply(action('w').unwrap(), 0.0, None); // ok: unit test
        assert!(!k.command(0.1, 0).enable);
        assert_eq!(k.command(0.1, 0).tool[0], 0.0, "disabled: no motion");
        k.apply(Action::ToggleEnable, 0.2, None);
        k.apply(action('w').unwrap(), 1.0, None); // ok: unit test
        assert_eq!(k.command(1.4, 0).tool[0], 0.05);
        assert_eq!(k.command(1.6, 0).tool[0], 0.0, "the hold ran out");
        k.apply(action('w').unwrap(), 2.0, None); // ok: unit test
        k.apply(action('x').unwrap(), 2.1, None); // ok: unit test
        assert_eq!(k.command(2.2, 0).tool[0], 0.0);
        k.apply(action('w').unwrap(), 3.0, None); // ok: unit test
        k.release('s');
        assert_eq!(k.command(3.1, 0).tool[0], 0.05, "another key's release changes nothing");
        k.release('w');
        assert_eq!(k.command(3.1, 0).tool[0], 0.0);
        assert_eq!(k.apply(Action::Quit, 4.0, None), Effect::Quit);
        assert!(!k.command(4.0, 0).enable, "quitting releases the dead-man");
    }

    #[test]
    fn speed_steps_are_bounded() {
        let mut k = KeyTeleop::new(0.05, 0.5);
        for _ in 0..50 {
            k.apply(Action::Faster, 0.0, None);
        }
        assert_eq!(k.linear, MAX_LINEAR);
        for _ in 0..50 {
            k.apply(Action::Slower, 0.0, None);
        }
        assert_eq!(k.linear, MIN_LINEAR);
        assert_eq!(k.angular, 4.0 * MIN_LINEAR);
    }

    #[test]
    fn parameter_keys_ask_the_bridge_for_whole_centimetre_steps() {
        let mut k = KeyTeleop::new(0.05, 0.5);
        assert_eq!(k.apply(action(']').unwrap(), 0.0, None), Effect::NoParameterState); // ok: unit test
        let s = state();
        let Effect::Parameters(c) = k.apply(action(']').unwrap(), 0.0, Some(&s)) else { panic!() }; // ok: unit test
        assert_eq!((c.set, c.stand_off), (ParameterCommand::SET_STAND_OFF, 0.11));
        let Effect::Parameters(c) = k.apply(action('{').unwrap(), 0.0, Some(&s)) else { panic!() }; // ok: unit test
        assert_eq!((c.set, c.detection_threshold), (ParameterCommand::SET_THRESHOLD, 0.29));
        let Effect::Parameters(c) = k.apply(action('v').unwrap(), 0.0, Some(&s)) else { panic!() }; // ok: unit test
        assert_eq!((c.set, c.avoidance_enabled), (ParameterCommand::SET_AVOIDANCE, false));
        assert_eq!(c.sequence, 3, "parameter commands are numbered");
    }
}
