//! Self-collision (PHYSICS.md step 3): every other point within 2·thickness pushes a point so the
//! pair would be 2·thickness apart; a point moves by the average of its pushes divided by the
//! steps per frame. Pushes are computed for all points from the same positions, then applied.

use glam::DVec3;

use crate::sim::collide::SpatialHash;
use crate::sim::{par, Cloth};

/// One point's summed pushes.
#[derive(Clone, Copy, Debug, Default)]
pub struct Push {
    pub sum: DVec3,
    /// pushes with a direction (coincident points give none)
    pub pushes: u32,
    /// points within 2·thickness
    pub near: u32,
}

/// From this many points the pair search runs on all threads: each point tests a dozen or so
/// candidates, so a few hundred points already outweigh a rayon join.
pub const PAR_MIN_POINTS: usize = 256;

/// Hash cell side for a thickness: twice the reach (2·thickness), so a point's neighbours lie at
/// most one cell further on each axis, on the side of the cell it is near, and a 50 × 50 cloth
/// has about 3.5 points a cell, which share the cell's row lookups. Measured on
/// labs/self_collision.toml (2 s, one thread, alternating runs): 1.5 reach took 131–135 µs a step
/// in self-collision against 116–128 for 2 reach (session 3: one reach 1.5 × slower still).
pub fn cell_size(thickness: f64) -> f64 {
    4.0 * thickness
}

/// Computes the pushes of every point (hash already built over `cloth.pos`) and returns the number
/// of pairs closer than 2·thickness.
///
/// Each pair is found once and pushes both ends (the push on one end is exactly the negative of
/// the other's: the same distance, `d` negated); a point's pushes are summed in the order the hash
/// reports its pairs, which depends on the positions alone, never on the threads.
pub fn compute_pushes(
    cloth: &Cloth,
    hash: &SpatialHash,
    thickness: f64,
    pushes: &mut Vec<Push>,
) -> usize {
    let reach = 2.0 * thickness;
    pushes.clear();
    pushes.resize(cloth.point_count(), Push::default());
    let mut pairs = 0;
    hash.for_each_pair(reach, PAR_MIN_POINTS, |p| {
        pairs += 1;
        let (a, b) = (p.a as usize, p.b as usize);
        pushes[a].near += 1;
        pushes[b].near += 1;
        // coincident points give no direction
        if p.d2 > 0.0 {
            let dist = p.d2.sqrt();
            let v = p.d * ((reach - dist) / dist);
            pushes[a].sum += v;
            pushes[a].pushes += 1;
            pushes[b].sum -= v;
            pushes[b].pushes += 1;
        }
    });
    pairs
}

/// Moves each free point by its average push / steps_per_frame.
pub fn apply_pushes(cloth: &mut Cloth, pushes: &[Push], steps_per_frame: u32) {
    let pinned = &cloth.pinned;
    let scale = 1.0 / steps_per_frame as f64;
    par::fill_in_place(&mut cloth.pos, |i, x| {
        let p = pushes[i];
        if !pinned[i] && p.pushes > 0 {
            *x += p.sum * (scale / p.pushes as f64);
        }
    });
}
