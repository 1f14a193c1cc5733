//! Tearing: a spring longer than threshold × rest breaks for good. Run after integration and
//! collisions, before the Provot pass (PHYSICS.md, step 6).

use crate::sim::kernels::upto;
use crate::sim::{Cloth, Stats};

/// Breaks every overstretched spring, recording each break in `stats`; returns how many broke.
pub fn tear(cloth: &mut Cloth, threshold: f64, step: u64, stats: &mut Stats) -> usize {
    let s = &mut cloth.springs;
    let pos = &cloth.pos;
    let mut broke = 0;
    for k in upto(s.a().len()) {
        if !s.alive()[k] {
            continue;
        }
        let limit = threshold * s.rest()[k];
        if pos[s.a()[k] as usize].distance_squared(pos[s.b()[k] as usize]) > limit * limit {
            s.kill(k);
            stats.spring_breaks += 1;
            stats.spring_breaks_by_kind[s.kind()[k] as usize] += 1;
            stats.last_break = Some((step, k));
            broke += 1;
        }
    }
    broke
}
