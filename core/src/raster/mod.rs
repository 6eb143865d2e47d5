//! The silhouette rasterizer (DESIGN §7): the eyes of the search.
//!
//! * [`Bitmask`] — a square 1-bit image over caller-provided `u64` words.
//! * [`fill`] — scanline fills of tapered capsules and convex polygons.
//! * [`Silhouette`] — graphs drawn edge by edge under the canonical camera,
//!   incrementally: draw the committed prefix once into a base mask, copy it,
//!   draw only a simulation's new edges.
//! * [`Overlap`] — the reward and IoU from popcounts.
//! * an embedded-graphics `DrawTarget` for [`Bitmask`].
//!
//! Nothing here allocates or panics: degenerate edges (zero length, behind
//! the camera, off screen, huge radius, NaN) draw nothing or are clipped.

mod bitmask;
pub mod fill;
mod reward;
mod silhouette;
mod target;

pub use bitmask::{Bitmask, MAX_SIZE};
pub use fill::Point;
pub use reward::Overlap;
pub use silhouette::{PipeRule, RadiusRules, Silhouette};
// The dimensions the host's mesh decoder shares with the rasterizer, so
// that a graph's silhouette is its asset's (pipe rules for bark, cactus
// pads, bridge members, piers and footings); the rasterizer's own tuning
// stays private to it.
pub use silhouette::{bridge_radius, is_pad_marker, FOOTING_HALF, PAD_THICKNESS, PIER_RADIUS, PINE_PIPE, TREE_PIPE};
