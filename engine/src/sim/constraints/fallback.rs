//! The Provot pass's exact finish: the blend back towards the start of the step when the sweeps
//! stop at their cap, and the strain left over.

use std::ops::ControlFlow;

use glam::DVec3;

use super::{Provot, GUARANTEED_TOLERANCE};
use crate::sim::Cloth;

impl Provot {
    /// Largest strain over the limit among the constrained springs (0 when none).
    pub(super) fn excess(&self, pos: &[DVec3]) -> f64 {
        (0..self.a.len())
            .filter(|&k| self.spring[k] != u32::MAX)
            .map(|k| self.slot_excess(pos, k))
            .fold(0.0, f64::max)
    }

    /// After a limited pass, the strain over the limit of the first spring in sweep order left
    /// over the bound (0 when none is): a lower bound on the largest. Each step needs only
    /// whether the bound holds (the frame statistics' `max_strain` says how far it fails), and
    /// stopping at the first spring saves checking all that are left queued.
    pub(super) fn left_over_excess(&self, pos: &[DVec3]) -> f64 {
        let mut first = 0.0;
        self.for_each_left_over(pos, |k| {
            first = self.slot_excess(pos, k);
            ControlFlow::Break(())
        });
        first
    }

    /// Calls `f(k)` for each constrained slot k over its bound after a limited pass, ascending,
    /// until `f` breaks; only the slots the pass left queued are checked (every other was
    /// checked within its bound after its ends last moved).
    pub(super) fn for_each_left_over(
        &self,
        pos: &[DVec3],
        mut f: impl FnMut(usize) -> ControlFlow<()>,
    ) {
        if !self.one_pass() {
            return self.order.for_each_left_over(pos, &self.this_round, f);
        }
        for (w, &queued) in self.one_left_over_queue().iter().enumerate() {
            let mut bits = queued;
            while bits != 0 {
                let k = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if self.over(pos, k) && f(k).is_break() {
                    return;
                }
            }
        }
    }

    /// Slot k's strain over the limit (0 within it).
    pub(super) fn slot_excess(&self, pos: &[DVec3], k: usize) -> f64 {
        let l = pos[self.a[k] as usize].distance(pos[self.b[k] as usize]);
        (l / self.rest[k] - (1.0 + self.limit)).max(0.0)
    }

    /// Moves `cloth.pos` to prev + t (pos − prev) with the largest t that meets the bound, or
    /// leaves it when the start-of-step positions `prev` break the bound themselves. Returns t.
    pub(super) fn fallback(&mut self, cloth: &mut Cloth) -> Option<f64> {
        let (x0, x1) = (&cloth.prev, &cloth.pos);
        if (0..self.a.len())
            .any(|k| x0[self.b[k] as usize].distance_squared(x0[self.a[k] as usize]) > self.tol2[k])
        {
            return None;
        }
        let hi = 1.0 + self.limit + GUARANTEED_TOLERANCE;
        // aim a hair inside the bound so rounding in the blend cannot land outside it
        let inside = 1.0 + self.limit + GUARANTEED_TOLERANCE * (1.0 - 1e-6);
        let mut t = 1.0f64;
        for k in 0..self.a.len() {
            let (a, b) = (self.a[k] as usize, self.b[k] as usize);
            let d0 = x0[b] - x0[a];
            let d1 = x1[b] - x1[a];
            if d1.length_squared() <= self.tol2[k] {
                continue;
            }
            let l = if d0.length() <= inside * self.rest[k] {
                inside * self.rest[k]
            } else {
                hi * self.rest[k]
            };
            t = t.min(blend_root(d0, d1, l));
        }
        let mut t = t.clamp(0.0, 1.0);
        // the root is exact up to rounding; shrink it until the check agrees (t = 0 is x0 itself)
        self.x1.clear();
        self.x1.extend_from_slice(&cloth.pos);
        let x1 = &self.x1;
        for _ in 0..64 {
            for (p, (x, &x0)) in cloth.pos.iter_mut().zip(cloth.prev.iter()).enumerate() {
                *x = x0 + t * (x1[p] - x0);
            }
            if (0..self.a.len()).all(|k| {
                cloth.pos[self.b[k] as usize].distance_squared(cloth.pos[self.a[k] as usize])
                    <= self.tol2[k]
            }) {
                return Some(t);
            }
            t = if t < 1e-12 { 0.0 } else { t * 0.5 };
        }
        cloth.pos.copy_from_slice(&cloth.prev);
        Some(0.0)
    }
}

/// The largest t ≥ 0 with |d0 + t (d1 − d0)| ≤ l, given |d0| ≤ l < |d1| (the feasible t of one
/// spring is an interval containing 0; this is its upper end).
pub fn blend_root(d0: DVec3, d1: DVec3, l: f64) -> f64 {
    let e = d1 - d0;
    let (qa, qb, qc) = (e.length_squared(), d0.dot(e), d0.length_squared() - l * l);
    if qa == 0.0 {
        return 1.0;
    }
    let disc = (qb * qb - qa * qc).max(0.0).sqrt();
    // the two forms of the same root, each free of cancellation on its side
    if qb <= 0.0 {
        (disc - qb) / qa
    } else {
        (-qc / (qb + disc)).max(0.0)
    }
}
