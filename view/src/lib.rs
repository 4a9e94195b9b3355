//! What standoff shows of a run, kept apart from the servo loop.
//!
//! - [`frame`]: one cycle as plain data ([`Frame`]), copied out of the loop
//!   without allocation and drawn elsewhere.
//! - [`state`]: a zone's state (clear, within the detection threshold,
//!   inside the stand-off distance d_r) and its colour.
//! - [`shapes`]: the scene's obstacles as drawable shapes, in their real
//!   geometry (boxes, polyhedra, faces, bars, meshes, spheres, the bounding
//!   box).
//! - [`nearest`]: each zone's nearest obstacle at any distance, for the
//!   zones the loop reports clear (the loop only looks within the
//!   threshold).
//! - [`tap`]: the hand-over from the loop's thread to the view's: a
//!   bounded queue, dropped frames counted, never a wait on the loop.
//! - `rerun` (feature `rerun`): the 3-D view, streamed to a Rerun viewer
//!   or saved as an `.rrd` recording.

pub mod frame;
pub mod nearest;
pub mod shapes;
pub mod state;
pub mod tap;

#[cfg(feature = "rerun")]
pub mod rerun;

pub use frame::{Frame, MAX_ARMS, ZoneLine};
pub use state::ZoneState;
pub use tap::{Tap, TapStats};
