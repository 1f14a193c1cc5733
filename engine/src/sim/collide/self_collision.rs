//! Self-collision (PHYSICS.md step 3): every other point within 2·thickness pushes a point so the
//! pair would be 2·thickness apart; a point moves by the average of its pushes divided by the
//! steps per frame. Pushes are computed for all points from the same positions, then applied.

use glam::DVec3;

use crate::sim::collide::NearList;
use crate::sim::Cloth;

/// One point's summed pushes.
#[derive(Clone, Copy, Debug, Default)]
pub struct Push {
    pub sum: DVec3,
    /// pushes with a direction (coincident points give none)
    pub pushes: u32,
    /// points within 2·thickness
    pub near: u32,
}

/// Hash cell side for a search radius: twice the radius, so a point's neighbours lie at most one
/// cell further on each axis, on the side of the cell it is near, and a 50 × 50 cloth has a few
/// points a cell, which share the cell's row lookups (1.5 radii and 1 radius were slower).
pub fn cell_size(radius: f64) -> f64 {
    2.0 * radius
}

/// Finds the pairs closer than 2·thickness: refreshes `near` from `cloth.pos`, with the next list
/// made ahead from `cloth.prev`'s step (`NearList::refresh_ahead`; returns whether the list in
/// use changed).
///
/// The hash's own search is serial (on the worker that makes the list ahead, or on the calling
/// thread): its parallel search buffers every pair it finds (40 bytes each) before the list
/// keeps 8, and a dense list is large. Measured: a 256 × 256
/// cloth of labs/self_collision.toml peaked at 360 MB resident with the parallel search, 149 MB
/// without (200 MB before the list); on 50 × 50, two threads, 7,900 against 7,600–8,400 steps/s.
pub fn find_pairs(cloth: &Cloth, near: &mut NearList, thickness: f64) -> bool {
    near.refresh_ahead(&cloth.pos, &cloth.prev, 2.0 * thickness, cell_size)
}

/// Every point's summed pushes, and which points have any: a pile touches itself at a few
/// hundred points of thousands, so only those are applied and cleared.
#[derive(Clone, Debug, Default)]
pub struct Pushes {
    /// per point (all zero but for `touched`)
    pub per_point: Vec<Push>,
    /// the points with a pair, in the order of their first pair
    pub touched: Vec<u32>,
}

/// Computes the pushes of every point (`near` refreshed over `cloth.pos` by [`find_pairs`]) and
/// returns the number of pairs closer than 2·thickness.
///
/// Each pair is found once and pushes both ends (the push on one end is exactly the negative of
/// the other's: the same distance, `d` negated); a point's pushes are summed in the order of the
/// list, which depends on the positions alone (now and when the list was made), never on the
/// threads.
pub fn compute_pushes(cloth: &Cloth, near: &NearList, pushes: &mut Pushes) -> usize {
    let Pushes { per_point, touched } = pushes;
    let n = cloth.point_count();
    if per_point.len() == n {
        for &t in touched.iter() {
            per_point[t as usize] = Push::default();
        }
    } else {
        per_point.clear();
        per_point.resize(n, Push::default());
    }
    touched.clear();
    // a point is touched once: pushing never reallocates
    touched.reserve(n);
    let reach = near.reach();
    let mut pairs = 0;
    near.for_each_pair(&cloth.pos, |p| {
        pairs += 1;
        // coincident points give no direction
        let push = (p.d2 > 0.0).then(|| {
            let dist = p.d2.sqrt();
            p.d * ((reach - dist) / dist)
        });
        // the two ends in turn (a ≠ b), each borrowed alone; a point's own additions keep the
        // list's order
        for (end, is_a) in [(p.a, true), (p.b, false)] {
            let e = &mut per_point[end as usize];
            if e.near == 0 {
                touched.push(end);
            }
            e.near += 1;
            if let Some(v) = push {
                // the push on `b` is exactly the negative of `a`'s
                if is_a {
                    e.sum += v;
                } else {
                    e.sum -= v;
                }
                e.pushes += 1;
            }
        }
    });
    pairs
}

/// Moves each free point by its average push / steps_per_frame.
pub fn apply_pushes(cloth: &mut Cloth, pushes: &Pushes, steps_per_frame: u32) {
    let scale = 1.0 / steps_per_frame as f64;
    for &t in &pushes.touched {
        let (t, p) = (t as usize, pushes.per_point[t as usize]);
        if !cloth.pinned[t] && p.pushes > 0 {
            cloth.pos[t] += p.sum * (scale / p.pushes as f64);
        }
    }
}
