//! Replaying a recorded run (`bridge run --record`) through a fresh
//! [`Cycle`], offline.
//!
//! The cycle is pure and its clock is injected, and the live loop gives it
//! each message's log stamp less the first one's (whole microseconds, see
//! [`crate::servo`]), so the same messages in the same order at the same
//! times must give the same commands, byte for byte. The replay feeds every
//! recorded input (statuses, teleop, parameter and trajectory commands,
//! other arms' statuses) through the same dispatch as the live loop, answers
//! the statuses the recorded run answered (a recorded command names the
//! status it answers by sequence number and time stamp; the others were
//! skipped as stale) at the place of the recorded command in the log, after
//! the inputs the live loop had drained before answering, and compares each
//! command it produces with the recorded one.
//!
//! What it shows: a recorded session can be re-examined step by step in a
//! debugger, and a change that alters the loop's behaviour shows up as the
//! first status whose command differs. What it cannot do is close the
//! loop: the recorded statuses are what the arm did under the recorded
//! commands, so replaying with other options (gains, stand-off) tells where
//! the commands would first have differed, not where the arm would have
//! gone.

use crate::cycle::Cycle;
use crate::servo::{Applied, Inputs, ServoConfig};
use standoff_lcm::log::{Event, LogError, LogReader};
use std::io::BufReader;
use std::path::Path;

/// Why a log could not be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log could not be opened.
    #[error("opening {path}")]
    Open {
        /// The log's path.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The log is not a valid LCM event log.
    #[error("reading {path}")]
    Log {
        /// The log's path.
        path: String,
        /// Where and how the log is broken.
        source: LogError,
    },
    /// The log holds no events (the path).
    #[error("{0}: no events")]
    Empty(String),
    /// The log holds no command to compare with (the path).
    #[error(
        "{0}: no command on the command channel: record with `bridge run --record`, on the same channels"
    )]
    NoCommands(String),
    /// The recorded unit's statuses cannot be read.
    #[error("{0}")]
    Unit(String),
}

/// What a replay found.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ReplayOutcome {
    /// Events in the log.
    pub events: u64,
    /// Valid statuses of the active arm in the log.
    pub statuses: u64,
    /// Statuses the recorded run answered (a recorded command names them).
    pub answered: u64,
    /// Of those, the commands the replay produced byte for byte.
    pub identical: u64,
    /// Of those, the commands the replay produced differently.
    pub differing: u64,
    /// Valid statuses the recorded run left unanswered (a newer one was
    /// already waiting); skipped in the replay too.
    pub unanswered: u64,
    /// Inputs that did not decode or were refused (as counted live).
    pub bad_inputs: u64,
    /// The sequence number of the first status whose command differs.
    pub first_difference: Option<i64>,
    /// The largest joint setpoint difference over the differing commands (rad).
    pub max_joint_difference: f64,
    /// The log ends inside an event (its recorder was killed): replayed up to it.
    pub truncated: bool,
    /// What follows the last event is not an event (junk appended, a
    /// damaged tail): why, and the events before it were replayed.
    pub junk_tail: Option<String>,
}

/// How the log's events ended.
#[derive(Debug, Clone, PartialEq)]
enum Tail {
    /// At the end of the file.
    End,
    /// Inside an event.
    Truncated,
    /// At bytes that are not an event, after at least one that was.
    Junk(String),
}

/// Visit the log's events in order. A log that ends inside an event (its
/// recorder was killed), or whose events are followed by bytes that are
/// not events, is read up to there; how it ended is returned. Bytes that
/// are not events before any event are an error (not an LCM log).
fn each_event(path: &Path, mut f: impl FnMut(Event)) -> Result<Tail, ReplayError> {
    let name = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| ReplayError::Open { path: name(), source })?;
    let mut reader = LogReader::new(BufReader::new(file));
    let mut read = 0u64;
    loop {
        match reader.next_event() {
            Ok(Some(e)) => {
                read += 1;
                f(e);
            }
            Ok(None) => return Ok(Tail::End),
            Err(LogError::Truncated) => return Ok(Tail::Truncated),
            Err(source @ (LogError::NoSync(_) | LogError::BadLengths { .. } | LogError::BadChannel(_)))
                if read > 0 =>
            {
                return Ok(Tail::Junk(format!("after event {read}: {source}")));
            }
            Err(source) => return Err(ReplayError::Log { path: name(), source }),
        }
    }
}

/// Replay the log at `path` through `cycle` (built with the recorded run's
/// options), on `cfg`'s channels.
///
/// Each status is answered where the log holds its recorded command, not
/// where the status came in: the live loop drains the socket before it
/// answers the newest status, so the inputs that arrived meanwhile (written
/// to the log before the command) were already applied when it answered.
pub fn replay(path: &Path, cfg: &ServoConfig, cycle: &mut Cycle) -> Result<ReplayOutcome, ReplayError> {
    let name = path.display().to_string();
    // One pass, in bounded memory whatever the log's length: every input,
    // in order, at its recorded time; each answer at its recorded command,
    // for a status still among the last WINDOW taken.
    let unit = crate::protocol::by_name(&cfg.unit, &cycle.db.arms[cycle.config.arm].model)
        .map_err(|e| ReplayError::Unit(e.to_string()))?;
    cycle.config.limit_margin = unit.limit_margin();
    cycle.config.step_from_every_held = unit.step_from_every_held();
    let mut r = Replayer {
        cfg,
        commands: 0,
        out: ReplayOutcome::default(),
        inputs: Inputs::new(unit),
        bytes: Vec::with_capacity(2048),
        waiting: std::collections::VecDeque::with_capacity(WINDOW),
    };
    let mut first_us = None;
    let tail = each_event(path, |e| {
        r.out.events += 1;
        let t = (e.utime - *first_us.get_or_insert(e.utime)) as f64 * 1e-6;
        if e.channel == cfg.command_channel {
            r.on_command(cycle, &e.data);
        } else {
            r.on_input(cycle, &e, t);
        }
    })?;
    // What is still waiting was never answered.
    r.out.unanswered += r.waiting.iter().filter(|w| !w.answered).count() as u64;
    r.out.truncated = tail == Tail::Truncated;
    if let Tail::Junk(why) = tail {
        r.out.junk_tail = Some(why);
    }
    if r.out.events == 0 {
        return Err(ReplayError::Empty(name));
    }
    if r.commands == 0 {
        return Err(ReplayError::NoCommands(name));
    }
    Ok(r.out)
}

/// A status's key: its sequence number and unit time, as a command names it.
type Key = (i64, i64);

/// How many of the latest valid statuses wait for the command that answers
/// them (the live loop answers the newest status it has, so its command
/// follows within a few).
const WINDOW: usize = 64;

/// A valid status waiting for its recorded command.
struct Waiting {
    key: Key,
    status: crate::protocol::ArmStatus,
    t: f64,
    /// A recorded command answered it (the first that names it counts).
    answered: bool,
}

/// The replay's state.
struct Replayer<'a> {
    cfg: &'a ServoConfig,
    /// Commands on the command channel that decoded.
    commands: u64,
    out: ReplayOutcome,
    inputs: Inputs,
    bytes: Vec<u8>,
    /// The latest valid statuses, oldest first.
    waiting: std::collections::VecDeque<Waiting>,
}

impl Replayer<'_> {
    /// A recorded command: answer the status it names, here, and compare.
    fn on_command(&mut self, cycle: &mut Cycle, data: &[u8]) {
        // Decoded as the unit's protocol does: standoff's commands name the
        // status they answer by number and utime, Drake's by utime alone.
        let Some(sent) = self.inputs.unit.decode_sent(data) else { return };
        self.commands += 1;
        let Some(w) = self.waiting.iter_mut().find(|w| {
            !w.answered && w.key.1 == sent.utime && sent.status_sequence.is_none_or(|s| s == w.key.0)
        }) else {
            return;
        };
        w.answered = true;
        let (status, ts, key) = (w.status, w.t, w.key);
        let out = &mut self.out;
        out.answered += 1;
        let same = match cycle.answer(self.inputs.unit.as_mut(), &status, ts, &mut self.bytes) {
            Ok(speak) => {
                let cmd = cycle.last_command();
                if let Some(tap) = &self.cfg.view {
                    tap.send(&crate::view::frame(cycle, ts, f64::NAN));
                }
                if !speak {
                    self.bytes.clear();
                }
                if self.bytes == data {
                    true
                } else {
                    let d = sent.position.map_or(f64::INFINITY, |p| (cmd.position - p).amax());
                    out.max_joint_difference = out.max_joint_difference.max(d);
                    false
                }
            }
            Err(_) => false,
        };
        if same {
            out.identical += 1;
        } else {
            out.differing += 1;
            out.first_difference.get_or_insert(key.0);
        }
    }

    /// Any other input, through the live loop's dispatch.
    fn on_input(&mut self, cycle: &mut Cycle, e: &Event, t: f64) {
        let out = &mut self.out;
        match self.inputs.apply(self.cfg, cycle, &e.channel, &e.data, t) {
            Applied::Status { valid: true, .. } => {
                out.statuses += 1;
                let key = (self.inputs.status.sequence, self.inputs.status.utime.unwrap_or(0));
                if self.waiting.len() == WINDOW
                    && let Some(old) = self.waiting.pop_front()
                    && !old.answered
                {
                    out.unanswered += 1;
                }
                self.waiting.push_back(Waiting { key, status: self.inputs.status, t, answered: false });
            }
            Applied::Status { valid: false, .. }
            | Applied::OtherArm { valid: false }
            | Applied::Teleop { valid: false }
            | Applied::Parameters(None | Some(Err(_)))
            | Applied::Trajectory(None | Some(Err(_)))
            | Applied::Range { decoded: false, .. }
            | Applied::Range { verdict: Some(Err(_)), .. } => out.bad_inputs += 1,
            Applied::OtherArm { valid: true }
            | Applied::Teleop { valid: true }
            | Applied::Parameters(Some(Ok(())))
            | Applied::Trajectory(Some(Ok(())))
            | Applied::Range { .. }
            | Applied::Other => {}
        }
    }
}
