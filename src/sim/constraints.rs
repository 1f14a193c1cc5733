//! Provot's constraint pass (SIGGRAPH 1995): no spring longer than (1 + limit) · rest.
//!
//! One sequential sweep does not guarantee it (fixing one spring stretches its neighbours), so the
//! pass sweeps until the largest excess found in a sweep is below a tolerance, up to a sweep cap
//! that is reported when hit. Sweeps go along the grid, alternately forward and backward, so a
//! correction travels the whole cloth in one sweep (colour-ordered sweeps move it two springs per
//! sweep and needed the full cap on the default cloth). A heavy cloth hanging from two pins puts
//! nearly every spring on its limit, where plain alternating projections crawl; corrections are
//! therefore over-relaxed (× OVER_RELAX) and aim SLACK below the limit. The pass is sequential:
//! it is a small share of a step at the grid sizes that use it.

use crate::sim::Cloth;
use glam::DVec3;

/// After every step no spring's strain exceeds the limit by more than this (unless the cap hit).
/// Springs within it are left alone, so the sweep that finds none beyond it moved nothing and
/// the bound holds exactly when the pass ends.
pub const GUARANTEED_TOLERANCE: f64 = 1e-4;

/// A corrected spring ends this strain below its limit.
pub const SLACK: f64 = 1e-3;

/// Over-relaxation of each correction (successive over-relaxation of the projections).
pub const OVER_RELAX: f64 = 1.5;

/// Sweeps per step at most.
pub const MAX_SWEEPS: u32 = 200;

/// What one Provot pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProvotReport {
    pub sweeps: u32,
    /// largest strain over the limit seen in the last sweep
    pub max_excess: f64,
    /// false when the sweep cap was hit first
    pub converged: bool,
}

/// The correction of spring `k` as a vector from its `a` end towards `b` (its excess length), and
/// that excess as a strain; zero when within the limit, broken, or both ends pinned.
#[inline]
fn correction(cloth: &Cloth, k: usize, limit: f64) -> (DVec3, f64) {
    let s = &cloth.springs;
    let (a, b) = (s.a[k] as usize, s.b[k] as usize);
    if !s.alive[k] || (cloth.pinned[a] && cloth.pinned[b]) {
        return (DVec3::ZERO, 0.0);
    }
    let d = cloth.pos[b] - cloth.pos[a];
    let l = d.length();
    let max_len = (1.0 + limit) * s.rest[k];
    if l <= max_len {
        return (DVec3::ZERO, 0.0);
    }
    // shorten a little below the limit: the pass then works inside the feasible set instead of
    // on its boundary, where neighbouring constraints meet nearly tangentially and alternating
    // projections crawl
    let target = (1.0 + limit - SLACK) * s.rest[k];
    (
        d * (OVER_RELAX * (l - target) / l),
        (l - max_len) / s.rest[k],
    )
}

#[inline]
fn apply(cloth: &mut Cloth, k: usize, c: DVec3) {
    let (a, b) = (cloth.springs.a[k] as usize, cloth.springs.b[k] as usize);
    match (cloth.pinned[a], cloth.pinned[b]) {
        (false, false) => {
            cloth.pos[a] += c * 0.5;
            cloth.pos[b] -= c * 0.5;
        }
        (true, false) => cloth.pos[b] -= c,
        (false, true) => cloth.pos[a] += c,
        (true, true) => {}
    }
}

/// Runs the pass; `scratch` is kept for a parallel variant and currently unused.
pub fn provot(cloth: &mut Cloth, limit: f64, scratch: &mut Vec<DVec3>) -> ProvotReport {
    provot_sweeps(cloth, limit, scratch, MAX_SWEEPS)
}

/// The pass with a given sweep cap.
pub fn provot_sweeps(
    cloth: &mut Cloth,
    limit: f64,
    _scratch: &mut Vec<DVec3>,
    max_sweeps: u32,
) -> ProvotReport {
    let order = std::mem::take(&mut cloth.springs.grid_order);
    let n = cloth.springs.len();
    let mut report = ProvotReport::default();
    let fix = |cloth: &mut Cloth, k: usize, max_excess: &mut f64| {
        let (v, e) = correction(cloth, k, limit);
        if e > GUARANTEED_TOLERANCE {
            apply(cloth, k, v);
        }
        *max_excess = max_excess.max(e);
    };
    for sweep in 1..=max_sweeps {
        let mut max_excess = 0.0f64;
        let forward = sweep % 2 == 1;
        if order.len() == n {
            if forward {
                for &k in &order {
                    fix(cloth, k as usize, &mut max_excess);
                }
            } else {
                for &k in order.iter().rev() {
                    fix(cloth, k as usize, &mut max_excess);
                }
            }
        } else if forward {
            for k in 0..n {
                fix(cloth, k, &mut max_excess);
            }
        } else {
            for k in (0..n).rev() {
                fix(cloth, k, &mut max_excess);
            }
        }
        report = ProvotReport {
            sweeps: sweep,
            max_excess,
            converged: max_excess <= GUARANTEED_TOLERANCE,
        };
        if report.converged {
            break;
        }
    }
    cloth.springs.grid_order = order;
    report
}

/// Largest strain over the limit of any spring the pass can fix (the check tests and `check` use).
pub fn max_excess_strain(cloth: &Cloth, limit: f64) -> f64 {
    (0..cloth.springs.len())
        .map(|k| correction(cloth, k, limit).1)
        .fold(0.0, f64::max)
}
