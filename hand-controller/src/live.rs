//! The live keyboard mode: the terminal, the panel and LCM together.
//!
//! A receiver thread decodes the bridge's reports (`PREFIX_DETECTION`,
//! `_AVOIDANCE`, `_TIMING`, `_PARAMETERS`) into the [`PanelState`]; the
//! main thread reads keys, publishes a teleop command every period
//! (dead-man as set by the operator), sends parameter commands on their
//! keys, and redraws. On quit — `Esc`, `Ctrl-C`, or any error — the dead-man
//! is released (three disabled commands) before the terminal is restored.

use crate::keys::{Action, Effect, KeyTeleop, action};
use crate::panel::{PanelState, render};
use ratatui::crossterm::event::{
    self, Event, KeyCode, KeyEventKind, KeyModifiers, KeyboardEnhancementFlags, PopKeyboardEnhancementFlags,
    PushKeyboardEnhancementFlags,
};
use standoff_lcm::codec::LcmType;
use standoff_lcm::socket::{LcmSocket, Udp};
use standoff_lcm::transport::LcmUrl;
use standoff_lcm::types::{AvoidanceReport, DetectionReport, LoopTiming, ParameterState, TeleopCommand};
use standoff_runtime::clock::utime;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Settings of the live mode.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Where to speak (an LCM URL).
    pub url: LcmUrl,
    /// Teleop commands go out here.
    pub teleop_channel: String,
    /// Parameter commands go out here.
    pub parameter_channel: String,
    /// The bridge's report prefix (`STANDOFF`).
    pub report_prefix: String,
    /// Teleop commands per second.
    pub rate: f64,
    /// Initial linear speed (m/s).
    pub speed: f64,
    /// Seconds a motion key keeps moving after its last press or repeat.
    pub hold: f64,
}

/// Why the keyboard mode stopped.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// stdin is not a terminal.
    #[error("the keyboard mode needs an interactive terminal (stdin is not one)")]
    NotATerminal,
    /// The terminal failed.
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
    /// The LCM socket failed.
    #[error("lcm: {0}")]
    Lcm(String),
}

fn lock(m: &Mutex<PanelState>) -> MutexGuard<'_, PanelState> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

/// Decode the bridge's reports into the panel state until `stop`.
fn receive(
    mut socket: LcmSocket,
    prefix: String,
    state: Arc<Mutex<PanelState>>,
    epoch: Instant,
    stop: Arc<AtomicBool>,
) {
    let ch = |s: &str| format!("{prefix}_{s}");
    let (det, av, tim, par) = (ch("DETECTION"), ch("AVOIDANCE"), ch("TIMING"), ch("PARAMETERS"));
    while !stop.load(Ordering::Relaxed) {
        let Some(m) = socket.recv(Duration::from_millis(50)) else { continue };
        let t = epoch.elapsed().as_secs_f64();
        let mut s = lock(&state);
        let ok = if m.channel == det {
            standoff_lcm::decode::<DetectionReport>(m.data).map(|d| s.detection = Some((d, t))).is_ok()
        } else if m.channel == av {
            standoff_lcm::decode::<AvoidanceReport>(m.data).map(|d| s.avoidance = Some((d, t))).is_ok()
        } else if m.channel == tim {
            standoff_lcm::decode::<LoopTiming>(m.data).map(|d| s.timing = Some((d, t))).is_ok()
        } else if m.channel == par {
            match standoff_lcm::decode::<ParameterState>(m.data) {
                Ok(p) => {
                    s.refusal = (!p.accepted).then(|| format!("refused: {}", p.reason));
                    s.parameters = Some((p, t));
                    true
                }
                Err(_) => false,
            }
        } else {
            continue;
        };
        s.messages += 1;
        if !ok {
            s.bad_messages += 1;
        }
    }
}

struct Publisher {
    socket: LcmSocket,
    bytes: Vec<u8>,
}

impl Publisher {
    /// Publish `m` (a refused send is counted by the socket; the next
    /// period's command follows anyway).
    fn send<T: LcmType>(&mut self, channel: &str, m: &T) {
        self.bytes.clear();
        m.encode(&mut self.bytes);
        let _ = self.socket.publish(channel, &self.bytes);
    }
}

/// Run the keyboard mode until the operator quits.
pub fn run(cfg: &LiveConfig) -> Result<(), LiveError> {
    if !std::io::stdin().is_terminal() {
        return Err(LiveError::NotATerminal);
    }
    let udp = Udp::open(&cfg.url).map_err(|e| LiveError::Lcm(e.to_string()))?;
    let rx = LcmSocket::new(udp.try_clone()?);
    let state = Arc::new(Mutex::new(PanelState::default()));
    let stop = Arc::new(AtomicBool::new(false));
    let epoch = Instant::now();
    let receiver = {
        let (state, stop, prefix) = (Arc::clone(&state), Arc::clone(&stop), cfg.report_prefix.clone());
        std::thread::Builder::new()
            .name("panel-rx".into())
            .spawn(move || receive(rx, prefix, state, epoch, stop))?
    };
    let mut publisher = Publisher { socket: LcmSocket::new(udp), bytes: Vec::new() };
    let mut terminal = ratatui::init();
    // Key releases, where the terminal can report them (kitty protocol).
    let releases = matches!(ratatui::crossterm::terminal::supports_keyboard_enhancement(), Ok(true))
        && ratatui::crossterm::execute!(
            std::io::stdout(),
            PushKeyboardEnhancementFlags(KeyboardEnhancementFlags::REPORT_EVENT_TYPES)
        )
        .is_ok();
    let result = drive(cfg, &mut terminal, &state, &mut publisher, epoch);
    if releases {
        let _ = ratatui::crossterm::execute!(std::io::stdout(), PopKeyboardEnhancementFlags);
    }
    // Release the dead-man whatever happened, then give the terminal back.
    for _ in 0..3 {
        publisher.send(
            &cfg.teleop_channel,
            &TeleopCommand { utime: utime(), enable: false, ..Default::default() },
        );
    }
    ratatui::restore();
    stop.store(true, Ordering::Relaxed);
    let _ = receiver.join();
    result
}

fn drive(
    cfg: &LiveConfig,
    terminal: &mut ratatui::DefaultTerminal,
    state: &Arc<Mutex<PanelState>>,
    publisher: &mut Publisher,
    epoch: Instant,
) -> Result<(), LiveError> {
    let mut keys = KeyTeleop::new(cfg.speed, cfg.hold);
    let period = Duration::from_secs_f64(1.0 / cfg.rate);
    let redraw = Duration::from_millis(50);
    let mut next_send = Instant::now();
    let mut next_draw = Instant::now();
    loop {
        let now = Instant::now();
        let wait = next_send.min(next_draw).saturating_duration_since(now);
        if event::poll(wait)? {
            let t = epoch.elapsed().as_secs_f64();
            if let Event::Key(k) = event::read()? {
                let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                let ctrl_l = k.code == KeyCode::Char('l') && k.modifiers.contains(KeyModifiers::CONTROL);
                if ctrl_l {
                    // Redraw everything (a terminal garbled by other output);
                    // a terminal that cannot be cleared is no reason to stop.
                    if terminal.clear().is_err() {
                        lock(state).notice = Some("this terminal cannot be cleared".into());
                    }
                    next_draw = Instant::now();
                    continue;
                }
                let act = match k.code {
                    _ if ctrl_c => Some(Action::Quit),
                    KeyCode::Esc => Some(Action::Quit),
                    KeyCode::Char(c) if k.kind == KeyEventKind::Release => {
                        keys.release(c);
                        None
                    }
                    KeyCode::Char(c) => action(c),
                    _ => None,
                };
                if let Some(a) = act {
                    let params = lock(state).parameters.as_ref().map(|(p, _)| p.clone());
                    match keys.apply(a, t, params.as_ref()) {
                        Effect::Quit => return Ok(()),
                        Effect::Parameters(mut c) => {
                            c.utime = utime();
                            publisher.send(&cfg.parameter_channel, &c);
                            let mut s = lock(state);
                            s.refusal = None;
                            s.notice = None;
                        }
                        Effect::NoParameterState => {
                            lock(state).notice = Some("no parameter state from the bridge yet".into());
                        }
                        Effect::None => {}
                    }
                }
            }
        }
        let now = Instant::now();
        if now >= next_send {
            let c = keys.command(epoch.elapsed().as_secs_f64(), utime());
            publisher.send(&cfg.teleop_channel, &c);
            next_send += period;
            if next_send < now {
                next_send = now + period;
            }
        }
        if now >= next_draw {
            let s = lock(state).clone();
            let t = epoch.elapsed().as_secs_f64();
            terminal.draw(|f| render(f, &s, &keys, t))?;
            next_draw = now + redraw;
        }
    }
}
