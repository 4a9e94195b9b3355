//! Gamepad input through gilrs (feature `gamepad`): the first connected
//! pad is read into a [`PadState`] and published as teleop rates at the
//! configured rate (mapping in [`crate::pad`]). North/South change the
//! speed; Start quits. On quit or when the pad disconnects, the dead-man is
//! released.

use crate::pad::{PadState, rates};
use gilrs::{Axis, Button, EventType, Gilrs};
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::LcmSocket;
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::TeleopCommand;
use standoff_runtime::clock::utime;
use std::time::{Duration, Instant};

/// Why the gamepad mode stopped.
#[derive(Debug, thiserror::Error)]
pub enum GamepadError {
    /// gilrs failed.
    #[error("gamepad: {0}")]
    Gilrs(String),
    /// No pad is connected.
    #[error("no gamepad connected")]
    NoPad,
    /// The LCM socket failed.
    #[error("lcm: {0}")]
    Lcm(String),
}

/// Publish the first pad's rates on `channel` until Start is pressed or the pad goes away.
pub fn run(url: &LcmUrl, channel: &str, rate: f64, speed: f64) -> Result<(), GamepadError> {
    let mut gilrs = Gilrs::new().map_err(|e| GamepadError::Gilrs(e.to_string()))?;
    let Some((id, pad)) = gilrs.gamepads().next() else { return Err(GamepadError::NoPad) };
    tracing::info!("reading {} (right bumper is the dead-man, Start quits)", pad.name());
    let mut socket = LcmSocket::open(url).map_err(|e| GamepadError::Lcm(e.to_string()))?;
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut linear = speed;
    let mut state = PadState::default();
    let mut bytes = Vec::new();
    let mut seq = 0i64;
    let mut send = |c: &TeleopCommand| {
        bytes.clear();
        c.encode(&mut bytes);
        let _ = socket.publish(channel, &bytes);
    };
    let mut next = Instant::now();
    'run: loop {
        while let Some(ev) = gilrs.next_event() {
            if ev.id != id {
                continue;
            }
            match ev.event {
                EventType::Disconnected => break 'run,
                EventType::ButtonPressed(Button::Start, _) => break 'run,
                EventType::ButtonPressed(Button::North, _) => linear = (linear * 1.25).min(0.2),
                EventType::ButtonPressed(Button::South, _) => linear = (linear * 0.8).max(0.005),
                _ => {}
            }
        }
        let g = gilrs.gamepad(id);
        let axis = |a| f64::from(g.value(a));
        let button = |b| g.is_pressed(b);
        state.left_x = -axis(Axis::LeftStickX);
        state.left_y = axis(Axis::LeftStickY);
        state.right_x = -axis(Axis::RightStickX);
        state.right_y = axis(Axis::RightStickY);
        state.left_trigger = g.button_data(Button::LeftTrigger2).map_or(0.0, |d| f64::from(d.value()));
        state.right_trigger = g.button_data(Button::RightTrigger2).map_or(0.0, |d| f64::from(d.value()));
        state.dpad_up = button(Button::DPadUp);
        state.dpad_down = button(Button::DPadDown);
        state.dpad_left = button(Button::DPadLeft);
        state.dpad_right = button(Button::DPadRight);
        state.dead_man = button(Button::RightTrigger);
        let r = rates(&state, linear, 4.0 * linear, 0.1);
        seq += 1;
        send(&TeleopCommand {
            utime: utime(),
            sequence: seq,
            enable: state.dead_man,
            mode: TeleopCommand::MODE_RATE,
            tool: [r[0], r[1], r[2], r[3], r[4], r[5]],
            arm_angle: r[6],
            buttons: 0,
        });
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        } else {
            next = Instant::now();
        }
    }
    for _ in 0..3 {
        seq += 1;
        send(&TeleopCommand { utime: utime(), sequence: seq, ..Default::default() });
    }
    Ok(())
}
