//! The operator's panel (the paper's GUI): what the bridge reports, shown
//! live. [`PanelState`] is fed the decoded reports; [`render`] draws it with
//! ratatui on any backend (a terminal, or a test buffer).
//!
//! The light: **green** — nothing within the detection threshold; **yellow**
//! — something is within it (the nearest distance is shown); **red** —
//! collided (a distance ≤ 0). Distances in cm and angles in degrees here,
//! at the edge; everything on the wire is SI.

use crate::keys::{AXES, KeyTeleop};
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph};
use standoff_lcm::types::{AvoidanceReport, DetectionReport, LoopTiming, ParameterState, Proximity};

/// The panel's light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Light {
    /// Nothing within the detection threshold.
    Clear,
    /// Something within the threshold, not touching.
    Within,
    /// A distance ≤ 0: the arm touches or penetrates an obstacle.
    Collided,
}

impl Light {
    /// The light for a detection report.
    pub fn of(d: &DetectionReport) -> Light {
        match nearest(d) {
            None => Light::Clear,
            Some(p) if p.distance <= 0.0 => Light::Collided,
            Some(_) => Light::Within,
        }
    }

    fn style(self) -> (Color, &'static str) {
        match self {
            Light::Clear => (Color::Green, "CLEAR"),
            Light::Within => (Color::Yellow, "WITHIN THRESHOLD"),
            Light::Collided => (Color::Red, "COLLIDED"),
        }
    }
}

/// The nearest of the reported proximities.
pub fn nearest(d: &DetectionReport) -> Option<&Proximity> {
    d.within.iter().filter(|p| p.distance.is_finite()).min_by(|a, b| a.distance.total_cmp(&b.distance))
}

/// Everything the panel shows, with the time (s) each part last arrived.
#[derive(Debug, Clone, Default)]
pub struct PanelState {
    /// The last detection report.
    pub detection: Option<(DetectionReport, f64)>,
    /// The last avoidance report.
    pub avoidance: Option<(AvoidanceReport, f64)>,
    /// The last timing report.
    pub timing: Option<(LoopTiming, f64)>,
    /// The parameters in force, as last reported.
    pub parameters: Option<(ParameterState, f64)>,
    /// The bridge's verdict on our last parameter command, when refused.
    pub refusal: Option<String>,
    /// A line for the operator (e.g. "waiting for the bridge").
    pub notice: Option<String>,
    /// Reports received.
    pub messages: u64,
    /// Reports that did not decode.
    pub bad_messages: u64,
}

/// Reports older than this are shown as stale.
pub const STALE_S: f64 = 1.0;

fn cm(x: f64) -> String {
    format!("{:7.1}", x * 100.0)
}

fn deg(x: f64) -> String {
    format!("{:7.1}", x.to_degrees())
}

fn segment_name(s: i8) -> &'static str {
    match s {
        0 => "upper arm",
        1 => "forearm",
        2 => "tool",
        _ => "?",
    }
}

fn pose_line(name: &str, x: &[f64; 7]) -> Line<'static> {
    let mut s = format!("{name:<10}");
    for (i, v) in x.iter().enumerate() {
        s.push_str(&if i < 3 { cm(*v) } else { deg(*v) });
    }
    Line::raw(s)
}

fn stale(at: f64, now: f64) -> bool {
    now - at > STALE_S
}

/// Draw the panel. `now` is on the same clock as the arrival times.
pub fn render(f: &mut Frame<'_>, s: &PanelState, keys: &KeyTeleop, now: f64) {
    let rows = Layout::vertical([
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(5),
        Constraint::Length(3),
        Constraint::Min(6),
    ])
    .split(f.area());
    let boxed = |lines: Vec<Line<'static>>, title: &'static str| {
        Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title))
    };
    f.render_widget(boxed(proximity_lines(s, now), " proximity "), rows[0]);
    f.render_widget(boxed(pose_lines(s), " tool pose and arm angle "), rows[1]);
    let mut avoidance = vec![avoidance_line(s), parameters_line(s)];
    avoidance.extend(guard_line(s));
    f.render_widget(boxed(avoidance, " avoidance "), rows[2]);
    f.render_widget(boxed(vec![teleop_line(s, keys, now)], " teleop "), rows[3]);
    f.render_widget(boxed(loop_lines(s), " loop · keys "), rows[4]);
}

/// Proximity and the light: the nearest obstacle, its points, each zone's.
fn proximity_lines(s: &PanelState, now: f64) -> Vec<Line<'static>> {
    let mut lines = Vec::new();
    match &s.detection {
        None => lines.push(Line::styled("waiting for detection reports…", Style::new().fg(Color::DarkGray))),
        Some((d, at)) => {
            let light = Light::of(d);
            let (color, word) = light.style();
            let dist = nearest(d).map_or("–".to_owned(), |p| format!("{:.1} cm", p.distance * 100.0));
            let mut head = vec![
                Span::styled(
                    format!(" ● {word} "),
                    Style::new().fg(Color::Black).bg(color).add_modifier(Modifier::BOLD),
                ),
                Span::raw(format!(
                    "  minimum distance {dist}   ({} within {:.1} cm)",
                    d.within.len(),
                    d.detection_threshold * 100.0
                )),
            ];
            if stale(*at, now) {
                head.push(Span::styled("  STALE", Style::new().fg(Color::Red)));
            }
            lines.push(Line::from(head));
            if let Some(p) = nearest(d) {
                lines.push(Line::raw(format!(
                    "nearest: {} ↔ {}   stand-off {:.1} cm",
                    segment_name(p.segment),
                    p.object,
                    p.stand_off * 100.0
                )));
                lines.push(Line::raw(format!(
                    "  P on obstacle ({}, {}, {}) cm    Q on arm ({}, {}, {}) cm",
                    cm(p.p[0]).trim(),
                    cm(p.p[1]).trim(),
                    cm(p.p[2]).trim(),
                    cm(p.q[0]).trim(),
                    cm(p.q[1]).trim(),
                    cm(p.q[2]).trim()
                )));
            }
            let zones = ["tool tip", "wrist", "elbow"];
            let mut z = String::from("zones:");
            for (i, name) in zones.iter().enumerate() {
                match d.zone(i) {
                    Some(p) => z.push_str(&format!("  {name} {:.1} cm ({})", p.distance * 100.0, p.object)),
                    None => z.push_str(&format!("  {name} –")),
                }
            }
            lines.push(Line::raw(z));
        }
    }
    lines
}

/// The reference, commanded and achieved task coordinates.
fn pose_lines(s: &PanelState) -> Vec<Line<'static>> {
    let mut lines = vec![Line::styled(
        format!(
            "{:<10}{:>7}{:>7}{:>7}{:>7}{:>7}{:>7}{:>7}",
            "", "x cm", "y cm", "z cm", "roll°", "pitch°", "yaw°", "φ°"
        ),
        Style::new().add_modifier(Modifier::BOLD),
    )];
    if let Some((a, _)) = &s.avoidance {
        lines.push(pose_line("reference", &a.reference));
        lines.push(pose_line("commanded", &a.commanded));
        lines.push(pose_line("achieved", &a.achieved));
    }
    lines
}

/// Whether avoidance is on and acting, and each zone's intrusion.
fn avoidance_line(s: &PanelState) -> Line<'static> {
    let mut l = Vec::new();
    match &s.avoidance {
        Some((a, _)) => {
            let (c, w) = match (a.enabled, a.applying) {
                (false, _) => (Color::Red, "avoidance OFF"),
                (true, true) => (Color::Yellow, "avoidance ON — applying perturbations"),
                (true, false) => (Color::Green, "avoidance ON — idle"),
            };
            l.push(Span::styled(w, Style::new().fg(c).add_modifier(Modifier::BOLD)));
            let mut z = String::new();
            for (i, name) in ["tip", "wrist", "elbow"].iter().enumerate() {
                if a.intrusion[i] > 0.0 {
                    z.push_str(&format!(
                        "   {name}: e {:.1} cm, spring {:.1} cm, damper {:.1} cm",
                        a.intrusion[i] * 100.0,
                        a.spring[i] * 100.0,
                        a.damper[i] * 100.0
                    ));
                }
            }
            l.push(Span::raw(z));
        }
        None => l.push(Span::raw("avoidance: no report yet")),
    }
    Line::from(l)
}

/// The parameters in force.
fn parameters_line(s: &PanelState) -> Line<'static> {
    match &s.parameters {
        Some((p, _)) => {
            let mut l = vec![Span::raw(format!(
                "stand-off d_r {:.1} cm   detection threshold {:.1} cm (max {:.1})",
                p.stand_off * 100.0,
                p.detection_threshold * 100.0,
                p.max_detection_threshold * 100.0
            ))];
            if p.remote_avoidance_off_allowed {
                let bold = Style::new().fg(Color::Red).add_modifier(Modifier::BOLD);
                l.push(Span::styled("   REMOTE AVOIDANCE-OFF ALLOWED", bold));
            }
            Line::from(l)
        }
        None => Line::raw("parameters: waiting for the bridge"),
    }
}

/// The hard guard: off, on, or cutting steps, its floor and margin.
fn guard_line(s: &PanelState) -> Option<Line<'static>> {
    let (a, _) = s.avoidance.as_ref()?;
    let bold = Modifier::BOLD;
    let floor = s.parameters.as_ref().map_or(0.0, |(p, _)| p.floor);
    let l = if !a.guard_enabled {
        vec![Span::styled("hard guard OFF", Style::new().fg(Color::Red).add_modifier(bold))]
    } else {
        let (c, w) = if a.guard_acting && !a.guard_link.is_empty() {
            (Color::Red, format!("held by the guard: {}, {}", a.guard_link, a.guard_object))
        } else if a.guard_acting {
            (Color::Red, "hard guard ACTING — step cut".to_owned())
        } else {
            (Color::Green, "hard guard on".to_owned())
        };
        vec![
            Span::styled(w, Style::new().fg(c).add_modifier(bold)),
            Span::raw(format!(
                "   floor {:.1} cm   margin {}   cut in {} cycles",
                floor * 100.0,
                if a.guard_margin >= 0.0 || a.guard_acting {
                    format!("{:.1} cm", a.guard_margin * 100.0)
                } else {
                    "—".to_owned()
                },
                a.guard_cycles
            )),
        ]
    };
    Some(Line::from(l))
}

/// The dead-man, the motion and speed, and any refusal.
fn teleop_line(s: &PanelState, keys: &KeyTeleop, now: f64) -> Line<'static> {
    let motion = match keys.motion(now) {
        Some((axis, sign)) if keys.enabled => format!("{}{}", if sign > 0.0 { "+" } else { "−" }, AXES[axis]),
        _ => "none".to_owned(),
    };
    let dm = if keys.enabled {
        Span::styled("ENABLED", Style::new().fg(Color::Green).add_modifier(Modifier::BOLD))
    } else {
        Span::styled("released", Style::new().fg(Color::DarkGray))
    };
    let mut l = vec![
        Span::raw("dead-man "),
        dm,
        Span::raw(format!(
            "   motion {motion}   speed {:.1} cm/s, {:.0}°/s",
            keys.linear * 100.0,
            keys.angular.to_degrees()
        )),
    ];
    if s.avoidance.as_ref().is_some_and(|(a, _)| a.teleop_held) {
        l.push(Span::styled(
            "   HELD: the arm cannot follow further (at the leash)",
            Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD),
        ));
    }
    if let Some(r) = s.refusal.as_ref().or(s.notice.as_ref()) {
        l.push(Span::styled(format!("   {r}"), Style::new().fg(Color::Red)));
    }
    Line::from(l)
}

/// The loop's counts and the keys.
fn loop_lines(s: &PanelState) -> Vec<Line<'static>> {
    let mut lines = Vec::new();
    if let Some((t, _)) = &s.timing {
        lines.push(Line::raw(format!(
            "loop: {} cycles, {} missed, {} overruns; response p99 {:.0} µs, max {:.0} µs; {} reports, {} bad",
            t.cycles, t.missed, t.overruns, t.response_us[1], t.response_us[3], s.messages, s.bad_messages
        )));
        let link = format!(
            "unanswered: {} stale, {} old, {} from a 2nd unit · refused: {} not allowed, {} bad · {} send errors",
            t.stale, t.old_status, t.foreign_status, t.not_allowed, t.bad_inputs, t.send_errors
        );
        let worrying = t.foreign_status > 0 || t.not_allowed > 0 || t.send_errors > 0;
        lines.push(Line::styled(link, Style::new().fg(if worrying { Color::Red } else { Color::Reset })));
    }
    for h in [
        "w/s a/d r/f: ±x ±y ±z   i/k j/l u/o: ±roll ±pitch ±yaw   q/e: ±arm angle   x: stop",
        "space: dead-man   +/-: speed   [ ]: stand-off ∓1 cm   { }: threshold ∓1 cm   v: avoidance   Ctrl-L: redraw   Esc: quit",
    ] {
        lines.push(Line::styled(h, Style::new().fg(Color::DarkGray)));
    }
    lines
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // ok: unit test
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn prox(object: &str, distance: f64) -> Proximity {
        Proximity {
            object: object.into(),
            distance,
            segment: 1,
            p: [1.0, 0.2, 1.3],
            q: [1.0, 0.3, 1.3],
            stand_off: 0.1,
            ..Default::default()
        }
    }

    fn screen(s: &PanelState, keys: &KeyTeleop) -> (String, ratatui::buffer::Buffer) {
        let mut term = Terminal::new(TestBackend::new(120, 30)).unwrap(); // ok: unit test
        term.draw(|f| render(f, s, keys, 0.5)).unwrap(); // ok: unit test
        let buf = term.backend().buffer().clone();
        let text: String = (0..buf.area.height)
            .map(|y| (0..buf.area.width).map(|x| buf[(x, y)].symbol().to_owned()).collect::<String>() + "\n")
            .collect();
        (text, buf)
    }

    fn colour_of(buf: &ratatui::buffer::Buffer, text: &str, word: &str) -> Color {
        let (y, line) = text.lines().enumerate().find(|(_, l)| l.contains(word)).unwrap(); // ok: unit test
        let col = line.find(word).map(|b| line[..b].chars().count()).unwrap(); // ok: unit test
        buf[(u16::try_from(col).unwrap(), u16::try_from(y).unwrap())].bg // ok: unit test
    }

    fn fg_of(buf: &ratatui::buffer::Buffer, text: &str, word: &str) -> Color {
        let (y, line) = text.lines().enumerate().find(|(_, l)| l.contains(word)).unwrap(); // ok: unit test
        let col = line.find(word).map(|b| line[..b].chars().count()).unwrap(); // ok: unit test
        buf[(u16::try_from(col).unwrap(), u16::try_from(y).unwrap())].fg // ok: unit test
    }

    #[test]
    fn the_light_is_green_clear_yellow_within_red_collided() {
        let mut d = DetectionReport { detection_threshold: 0.3, ..Default::default() };
        assert_eq!(Light::of(&d), Light::Clear);
        d.within = vec![prox("far", 0.2), prox("window_top", 0.07)];
        assert_eq!(Light::of(&d), Light::Within);
        assert_eq!(nearest(&d).unwrap().object, "window_top"); // ok: unit test
        d.within.push(prox("pedestal", -0.004));
        assert_eq!(Light::of(&d), Light::Collided);
    }

    #[test]
    fn the_panel_says_when_teleop_is_held_at_the_leash() {
        let keys = KeyTeleop::new(0.05, 0.5);
        let mut s = PanelState {
            avoidance: Some((AvoidanceReport { enabled: true, ..Default::default() }, 0.4)),
            ..Default::default()
        };
        let (text, _) = screen(&s, &keys);
        assert!(!text.contains("HELD"), "{text}");
        s.avoidance = Some((AvoidanceReport { enabled: true, teleop_held: true, ..Default::default() }, 0.4));
        let (text, buf) = screen(&s, &keys);
        assert!(text.contains("HELD: the arm cannot follow further"), "{text}");
        assert_eq!(fg_of(&buf, &text, "HELD"), Color::Yellow);
    }

    #[test]
    fn the_panel_shows_the_light_the_nearest_pair_and_the_parameters() {
        let keys = KeyTeleop::new(0.05, 0.5);
        let mut s = PanelState::default();
        let (text, _) = screen(&s, &keys);
        assert!(text.contains("waiting for detection reports"));
        let d = DetectionReport {
            detection_threshold: 0.3,
            within: vec![prox("window_top", 0.07)],
            ..Default::default()
        };
        s.detection = Some((d.clone(), 0.4));
        s.parameters = Some((
            ParameterState {
                stand_off: 0.1,
                detection_threshold: 0.3,
                max_detection_threshold: 0.4,
                avoidance_enabled: true,
                floor: 0.05,
                ..Default::default()
            },
            0.4,
        ));
        s.avoidance = Some((
            AvoidanceReport {
                enabled: true,
                applying: true,
                guard_enabled: true,
                guard_acting: true,
                guard_margin: 0.004,
                guard_cycles: 12,
                achieved: [1.15, 0.0, 1.3, 0.0, 0.0, 0.0, 0.5],
                intrusion: [0.03, -1.0, -1.0],
                ..Default::default()
            },
            0.4,
        ));
        let (text, buf) = screen(&s, &keys);
        assert!(text.contains("WITHIN THRESHOLD"), "{text}");
        assert_eq!(colour_of(&buf, &text, "WITHIN"), Color::Yellow);
        assert!(text.contains("minimum distance 7.0 cm"), "{text}");
        assert!(text.contains("forearm ↔ window_top"), "{text}");
        assert!(text.contains("stand-off d_r 10.0 cm   detection threshold 30.0 cm (max 40.0)"), "{text}");
        assert!(text.contains("applying perturbations"), "{text}");
        assert!(text.contains("floor 5.0 cm   margin 0.4 cm   cut in 12 cycles"), "{text}");
        s.timing =
            Some((LoopTiming { cycles: 400, foreign_status: 3, not_allowed: 2, ..Default::default() }, 0.4));
        let (text, buf) = screen(&s, &keys);
        assert!(text.contains("3 from a 2nd unit") && text.contains("2 not allowed"), "{text}");
        assert_eq!(fg_of(&buf, &text, "unanswered"), Color::Red);
        assert_eq!(fg_of(&buf, &text, "hard guard ACTING"), Color::Red);
        assert!(text.contains("  115.0"), "achieved x in cm: {text}");
        assert!(text.contains("   28.6"), "arm angle 0.5 rad in degrees: {text}");
        // Where the guard holds the arm, named.
        if let Some((a, _)) = s.avoidance.as_mut() {
            a.guard_link = "forearm".into();
            a.guard_object = "window".into();
        }
        let (text, buf) = screen(&s, &keys);
        assert!(text.contains("held by the guard: forearm, window"), "{text}");
        assert_eq!(fg_of(&buf, &text, "held by the guard"), Color::Red);
        let mut d = d;
        d.within.push(prox("pedestal", -0.01));
        s.detection = Some((d, 0.4));
        let (text, buf) = screen(&s, &keys);
        assert_eq!(colour_of(&buf, &text, "COLLIDED"), Color::Red);
        s.detection = Some((DetectionReport::default(), -2.0));
        let (text, buf) = screen(&s, &keys);
        assert_eq!(colour_of(&buf, &text, "CLEAR"), Color::Green);
        assert!(text.contains("STALE"), "a report 2.5 s old is flagged");
    }
}
