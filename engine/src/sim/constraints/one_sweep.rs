//! The course's single sweep on a grid (`sim.provot_sweeps = 1`): one pass of
//! [`OneSweep`](crate::sim::kernels::one_sweep::OneSweep), and which springs it can have left
//! over the bound.

use glam::DVec3;

use super::{Provot, ProvotReport};

impl Provot {
    /// Whether the pass is the single sweep's one pass (`refresh` builds its order for every
    /// grid at one sweep), whose left-over springs come from its fixes, not the worklist's
    /// queues.
    pub(super) fn one_pass(&self) -> bool {
        self.params.sweeps == 1 && self.one.is_some()
    }

    /// One forward sweep over the grid's order, reporting as `max_excess` the strain over the
    /// limit of a spring it left over the bound ([`Provot::one_left_over`]), a lower bound on the
    /// largest.
    pub(super) fn one_sweep(&mut self, pos: &mut [DVec3]) -> ProvotReport {
        let one = self
            .one
            .as_mut()
            .expect("refresh builds the single sweep's order");
        let parallel = rayon::current_num_threads() > 1;
        one.run(pos, self.params.over_relax, parallel);
        let fixes = one.fix_count() as u64;
        let left_over = self.one_left_over(pos);
        ProvotReport {
            sweeps: 1,
            max_excess: left_over.map_or(0.0, |k| self.slot_excess(pos, k)),
            converged: left_over.is_none(),
            fallback: None,
            // each constrained spring once, at its turn
            spring_checks: self.constrained as u64,
            fixes,
        }
    }

    /// The constrained springs at the points the latest single sweep's fixes moved, from its
    /// last fix back (a spring may come more than once): the only springs that can be over the
    /// bound after it, as every other was checked with its ends where they end up.
    fn one_suspects(&self) -> impl Iterator<Item = usize> + '_ {
        let fixes = self.one.iter().flat_map(|one| one.fixes().rev());
        let moved = fixes.flat_map(|k| {
            [(self.a[k], self.wa[k]), (self.b[k], self.wb[k])]
                .into_iter()
                .filter(|&(_, w)| w != 0.0)
                .map(|(p, _)| p as usize)
        });
        moved.flat_map(|p| {
            self.order.point_list(p).iter().flat_map(|e| {
                let (mut bits, first) = (e.bits, e.word as usize * 64);
                std::iter::from_fn(move || {
                    let bit = (bits != 0).then(|| bits.trailing_zeros() as usize)?;
                    bits &= bits - 1;
                    Some(first + bit)
                })
            })
        })
    }

    /// A constrained spring over the bound after [`Provot::one_sweep`], if any: the first of
    /// [`Provot::one_suspects`] that is. A step needs only whether the bound holds, and after a
    /// sweep that fixed hundreds of springs one is found within the first few.
    pub(super) fn one_left_over(&self, pos: &[DVec3]) -> Option<usize> {
        self.one_suspects().find(|&k| self.over(pos, k))
    }

    /// The springs [`Provot::one_left_over`] checks, as a queue over the order's slots.
    pub(super) fn one_left_over_queue(&self) -> Vec<u64> {
        let mut queue = vec![0u64; self.a.len().div_ceil(64)];
        for k in self.one_suspects() {
            queue[k / 64] |= 1 << (k % 64);
        }
        queue
    }

    /// Whether slot k's spring is over the bound: the sweeps' own check.
    pub(super) fn over(&self, pos: &[DVec3], k: usize) -> bool {
        let (a, b) = (self.a[k] as usize, self.b[k] as usize);
        pos[b].distance_squared(pos[a]) > self.tol2[k]
    }
}
