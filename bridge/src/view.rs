//! `--rerun` and `--rrd FILE`: the 3-D view of a run (arm, obstacles,
//! nearest-obstacle lines, paths and plots; `standoff_view::rerun`).
//!
//! The loop copies each answered cycle into a [`Frame`] ([`frame`]) and
//! hands it to the view's thread through a [`Tap`]; the drawing, the
//! forward kinematics of every arm and the wide nearest query all run on
//! that thread. The Rerun backend is the `rerun` cargo feature; a bridge
//! built without it refuses the two options with the command that builds it.

use crate::cycle::Cycle;
use crate::scenario::run::task7;
use clap::Args;
use controller::detection::{Database, Zone};
use standoff_view::{Frame, MAX_ARMS, Tap, ZoneLine};
use std::path::PathBuf;

/// The view's options (`bridge run`, `demo`, `scenario`, `replay`).
#[derive(Debug, Args, Clone, Default, PartialEq)]
pub struct ViewArgs {
    /// Stream a 3-D view to a Rerun viewer: the one listening on Rerun's default port, else `rerun` started from the PATH (`pip install rerun-sdk==0.36.3`). Needs a bridge built with `--features rerun`.
    #[arg(long)]
    pub rerun: bool,
    /// Save the 3-D view as a Rerun recording instead (open it with `rerun FILE`). Needs a bridge built with `--features rerun`.
    #[arg(long, value_name = "FILE", conflicts_with = "rerun")]
    pub rrd: Option<PathBuf>,
}

impl ViewArgs {
    /// Whether a view was asked for.
    pub fn wanted(&self) -> bool {
        self.rerun || self.rrd.is_some()
    }
}

/// The cycle's state after answering a status at loop time `t` (s), with
/// its compute time (µs; NaN offline). No allocation.
pub fn frame(cycle: &Cycle, t: f64, compute_us: f64) -> Frame {
    let mut f = Frame { t, threshold: cycle.db.threshold, active: cycle.config.arm, ..Frame::default() };
    f.arm_count = cycle.db.arms.len().min(MAX_ARMS);
    for (slot, arm) in f.arms.iter_mut().zip(&cycle.db.arms) {
        slot.copy_from_slice(arm.pose.q.as_slice());
    }
    let zones = &cycle.detection().zones;
    for (slot, zone) in f.zones.iter_mut().zip(Zone::ALL) {
        *slot = zones.get(zone).map(|p| ZoneLine {
            object: p.object,
            obstacle_point: p.p.into(),
            axis_point: p.q.into(),
            link_radius: p.link_radius,
            distance: p.distance,
            stand_off: cycle.stand_off_for(p),
        });
    }
    f.reference = cycle.outcome.reference.as_ref().map_or([f64::NAN; 7], task7);
    f.commanded = cycle.outcome.commanded.as_ref().map_or([f64::NAN; 7], task7);
    let st = cycle.avoidance().status();
    f.spring = st.zones.map(|z| z.spring);
    f.damper = st.zones.map(|z| z.damper);
    f.guard_acted = cycle.outcome.guard.acted;
    f.compute_us = compute_us;
    f
}

/// What a view did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewSummary {
    /// Frames drawn.
    pub frames: u64,
    /// Frames the loop dropped because the view was behind.
    pub dropped: u64,
}

/// An open view: the queue's loop end and the view's thread.
#[derive(Debug)]
pub struct ViewSession {
    tap: Tap,
    #[cfg(feature = "rerun")]
    thread: std::thread::JoinHandle<Result<u64, standoff_view::rerun::ViewError>>,
    what: String,
}

/// The bridge was built without the view.
#[cfg(not(feature = "rerun"))]
fn unavailable() -> anyhow::Error {
    anyhow::anyhow!(
        "--rerun/--rrd: this bridge was built without the 3-D view; build it with \
         `cargo build --release -p bridge --features rerun` (Rerun's SDK, ~450 crates)"
    )
}

impl ViewSession {
    /// Open the view the options ask for (none: `Ok(None)`), showing the
    /// scene of `db`, for frames of the runs named `runs` (by index).
    pub fn open(args: &ViewArgs, db: &Database, runs: &[&str]) -> anyhow::Result<Option<ViewSession>> {
        if !args.wanted() {
            return Ok(None);
        }
        #[cfg(not(feature = "rerun"))]
        {
            let _ = (db, runs);
            Err(unavailable())
        }
        #[cfg(feature = "rerun")]
        {
            use standoff_view::rerun::{RerunView, Target, drain};
            let (target, what) = match &args.rrd {
                Some(p) => (Target::File(p.clone()), format!("recording {}", p.display())),
                None => (Target::Viewer, "the Rerun viewer".to_owned()),
            };
            let view = RerunView::new("standoff", &target, db, runs)?;
            let (tap, rx) = Tap::new(standoff_view::tap::CAPACITY);
            // At nice 10: on a small machine the view's bursts (Rerun
            // encodes and writes in batches) yield to the servo loop.
            let thread = std::thread::Builder::new().name("bridge-view".into()).spawn(move || {
                if let Err(e) = standoff_runtime::rt::nice(10) {
                    tracing::debug!("the view's thread keeps its priority: {e}");
                }
                drain(view, &rx)
            })?;
            Ok(Some(ViewSession { tap, thread, what }))
        }
    }

    /// The loop end for frames of run `run`: waiting when the view is
    /// behind (offline runs), else dropping (the live loop).
    pub fn tap(&self, run: u8, wait: bool) -> Tap {
        self.tap.for_run(run, wait)
    }

    /// Where the view goes, for messages.
    pub fn what(&self) -> &str {
        &self.what
    }

    /// Close the queue, let the view draw what it holds, and flush it.
    /// Every tap handed out must have been dropped first.
    pub fn finish(self) -> anyhow::Result<ViewSummary> {
        let stats = self.tap.stats().clone();
        drop(self.tap);
        #[cfg(feature = "rerun")]
        let frames = self.thread.join().map_err(|_| anyhow::anyhow!("the view's thread panicked"))??;
        #[cfg(not(feature = "rerun"))]
        let frames = 0;
        Ok(ViewSummary { frames, dropped: stats.dropped.load(std::sync::atomic::Ordering::Relaxed) })
    }
}
