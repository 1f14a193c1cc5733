//! The Gauss–Seidel rounds of one region of a [`super::SweepOrder`]: checks and fixes in
//! order, in place on positions shared by the two halves' threads.

use glam::DVec3;

use super::{Cuts, SlotAim, SlotCheck, WordBits, SCAN_GROUP};
use crate::sim::kernels::upto;

/// The positions the rounds move, shared by the two halves' rounds on two threads.
///
/// Invariant (what makes `get` and `add` sound): made only in
/// [`SweepOrder::sweep`](super::SweepOrder::sweep) from the order's own cloth, and indexed only
/// with the ends of the order's constrained slots, which
/// [`SweepOrder::new`](super::SweepOrder::new) checked are below its length and disjoint between
/// the halves, the only rounds that run at once; the `&mut` borrow it came from outlives every
/// copy.
#[derive(Clone, Copy)]
pub(super) struct SharedPoints {
    ptr: *mut DVec3,
}

// SAFETY: the threads that use copies at once touch disjoint points (the invariant above)
unsafe impl Send for SharedPoints {}
unsafe impl Sync for SharedPoints {}

impl SharedPoints {
    pub(super) fn new(pos: &mut [DVec3]) -> SharedPoints {
        SharedPoints {
            ptr: pos.as_mut_ptr(),
        }
    }

    #[inline(always)]
    fn get(self, p: usize) -> DVec3 {
        // SAFETY: p is an end of a constrained slot: in bounds, this thread's (the invariant)
        unsafe { *self.ptr.add(p) }
    }

    #[inline(always)]
    fn add(self, p: usize, d: DVec3) {
        // SAFETY: as in `get`
        unsafe { *self.ptr.add(p) += d }
    }
}

/// The sweep order's slot arrays, borrowed apart from the queues so the rounds keep them in
/// registers instead of reloading them after every fix.
pub(super) struct Slots<'a> {
    pub(super) checks: &'a [SlotCheck],
    pub(super) aims: &'a [SlotAim],
    pub(super) over_relax: f64,
    pub(super) offsets: &'a [u32],
    pub(super) words: &'a [WordBits],
    pub(super) merged: Option<Merged<'a>>,
}

/// `SweepOrder::slot_words` and the rest, borrowed.
#[derive(Clone, Copy)]
pub(super) struct Merged<'a> {
    pub(super) offsets: &'a [u32],
    pub(super) words: &'a [WordBits],
    pub(super) cuts: &'a [Cuts],
    /// the order has more than one region (else every entry of a list is in k's region)
    pub(super) split: bool,
}

/// The rounds of one region of the sweep order: its queues (`this` and `next`, its words from
/// `base` on) and where it queues springs of other regions (`out`, words from `out_base` on).
///
/// Two cache lines apart: the two halves' sweeps sit side by side on the caller's stack and each
/// fix writes its counters, which would otherwise share a line between the two threads.
#[repr(align(128))]
pub(super) struct Sweep<'a, 's> {
    slots: &'a Slots<'s>,
    base: usize,
    this: &'a mut [u64],
    next: &'a mut [u64],
    out_base: usize,
    out: &'a mut [u64],
    pub(super) fixes: u64,
    pub(super) checks: u64,
}

impl<'a, 's> Sweep<'a, 's> {
    pub(super) fn new(
        slots: &'a Slots<'s>,
        base: usize,
        this: &'a mut [u64],
        next: &'a mut [u64],
        out_base: usize,
        out: &'a mut [u64],
    ) -> Self {
        Sweep {
            slots,
            base,
            this,
            next,
            out_base,
            out,
            fixes: 0,
            checks: 0,
        }
    }

    /// Rounds, alternately forward and backward, until one queues nothing for the next (true)
    /// or `budget` rounds ran with more queued (false). Returns the rounds run.
    pub(super) fn converge(&mut self, pos: SharedPoints, budget: u32) -> (u32, bool) {
        // only the first queue needs a scan: a round empties `this`, and `next` holds something
        // exactly when the round says it queued something
        if self.this.iter().all(|&w| w == 0) {
            return (0, true);
        }
        let mut rounds = 0;
        let mut forward = true;
        loop {
            if rounds >= budget {
                return (rounds, false);
            }
            let queued = if forward {
                self.round::<true>(pos)
            } else {
                self.round::<false>(pos)
            };
            rounds += 1;
            if !queued {
                return (rounds, true);
            }
            forward = !forward;
            // the next round's queue becomes this one's (which the last round emptied)
            std::mem::swap(&mut self.this, &mut self.next);
        }
    }

    /// Checks and fixes the slots queued in `this`, in order (ascending when FORWARD), emptying
    /// it; returns whether anything was queued for the next round.
    fn round<const FORWARD: bool>(&mut self, pos: SharedPoints) -> bool {
        let words = self.this.len();
        let (mut queued, mut checks) = (0u64, 0u64);
        // a few words at a time, skipping empty groups with one test: most of a round's words
        // are empty
        let mut step = 0;
        while step < words {
            let n = SCAN_GROUP.min(words - step);
            let g = if FORWARD { step } else { words - step - n };
            let any = match <&[u64; SCAN_GROUP]>::try_from(&self.this[g..g + n]) {
                Ok(group) => group.iter().fold(0, |any, &w| any | w),
                Err(_) => 1,
            };
            if any != 0 {
                for i in upto(n) {
                    let w = if FORWARD { g + i } else { g + n - 1 - i };
                    self.word::<FORWARD>(pos, w, &mut queued, &mut checks);
                }
            }
            step += n;
        }
        self.checks += checks;
        queued != 0
    }

    /// Checks and fixes the slots queued in word `w` of `this`, in order, emptying it (and
    /// what its fixes queue into it ahead of them).
    #[inline(always)]
    fn word<const FORWARD: bool>(
        &mut self,
        pos: SharedPoints,
        w: usize,
        queued: &mut u64,
        checks: &mut u64,
    ) {
        // the word's bits stay in a register; a fix queues into the (emptied) word in memory
        let mut bits = self.this[w];
        if bits == 0 {
            return;
        }
        self.this[w] = 0;
        let first = (self.base + w) * 64;
        let slots: &[SlotCheck; 64] = self.slots.checks[first..first + 64]
            .try_into()
            .expect("checks padded to whole words");
        while bits != 0 {
            let bit = if FORWARD {
                bits.trailing_zeros()
            } else {
                63 - bits.leading_zeros()
            };
            bits &= !(1u64 << bit);
            *checks += 1;
            let slot = slots[bit as usize];
            let (a, b) = (slot.a as usize, slot.b as usize);
            let d = pos.get(b) - pos.get(a);
            let l2 = d.length_squared();
            if l2 > slot.tol2 {
                // d by components, so it stays in registers
                let (k, d) = (first + bit as usize, (d.x, d.y, d.z));
                *queued |= self.fix::<FORWARD>(pos, k, (a, b), d, l2);
                // a fix may queue springs further on in this word
                bits |= std::mem::take(&mut self.this[w]);
            }
        }
    }

    /// Shortens slot `k` (ends `a`, `b`, `d` = pos[b] − pos[a] with |d|² = `l2`), which is beyond
    /// the bound, towards its target (over-relaxed), and queues the springs at the points it
    /// moved: ahead of `k` in this round's order into this round, behind it into the next
    /// (nonzero return: something was), another region's into `out`.
    #[inline(never)]
    fn fix<const FORWARD: bool>(
        &mut self,
        pos: SharedPoints,
        k: usize,
        (a, b): (usize, usize),
        (dx, dy, dz): (f64, f64, f64),
        l2: f64,
    ) -> u64 {
        let d = DVec3::new(dx, dy, dz);
        self.fixes += 1;
        let sl = self.slots;
        let aim = sl.aims[k];
        // d.length() as the plain pass computes it: the square root of the same dot product
        let l = l2.sqrt();
        let c = d * (sl.over_relax * (l - aim.target) / l);
        if let Some(m) = sl.merged {
            if aim.wa != 0.0 {
                pos.add(a, c * aim.wa as f64);
            }
            if aim.wb != 0.0 {
                pos.add(b, c * -aim.wb as f64);
            }
            let list = &m.words[m.offsets[k] as usize..m.offsets[k + 1] as usize];
            if !m.split {
                return self.queue_region::<FORWARD>(k, list, m.cuts[k].own as usize);
            }
            return self.queue_split::<FORWARD>(k, list, m.cuts[k]);
        }
        let mut queued = 0;
        for (p, w, cuts) in [(a, aim.wa, aim.cuts[0]), (b, -aim.wb, aim.cuts[1])] {
            let w = w as f64;
            if w == 0.0 {
                continue;
            }
            pos.add(p, c * w);
            let list = &sl.words[sl.offsets[p] as usize..sl.offsets[p + 1] as usize];
            queued |= self.queue_split::<FORWARD>(k, list, cuts);
        }
        queued
    }

    /// Queues the springs of `list` (ascending words, cut by `cuts` into those before k's
    /// region, k's region with k's own word, and those after) for a fix of slot `k`: k's
    /// region's by [`Sweep::queue_region`], other regions' into `out`.
    #[inline(always)]
    fn queue_split<const FORWARD: bool>(&mut self, k: usize, list: &[WordBits], cuts: Cuts) -> u64 {
        let (first, own, end) = (
            cuts.own_first as usize,
            cuts.own as usize,
            cuts.own_end as usize,
        );
        let queued = self.queue_region::<FORWARD>(k, &list[first..end], own - first);
        for e in list[..first].iter().chain(&list[end..]) {
            self.out[e.word as usize - self.out_base] |= e.bits;
        }
        queued
    }

    /// Queues the springs of `list` (words of k's region, ascending, k's own word at `own`)
    /// for a fix of slot `k`: those ahead of k in this round's order into this round, those
    /// behind into the next; nonzero when something went to the next.
    ///
    /// The queue writes are unchecked: `SweepOrder::new` built every slot's lists (`Cuts`, the
    /// merged lists) from its region's words, which `this` and `next` cover from `base` on.
    #[inline(always)]
    fn queue_region<const FORWARD: bool>(
        &mut self,
        k: usize,
        list: &[WordBits],
        own: usize,
    ) -> u64 {
        let base = self.base;
        // k's word, and within it the bits after and before k's
        let (own_word, bit) = (k / 64 - base, k % 64);
        let (after_k, before_k) = ((!1u64) << bit, (1u64 << bit) - 1);
        let (own_ahead, own_behind) = if FORWARD {
            (after_k, before_k)
        } else {
            (before_k, after_k)
        };
        let (lower, upper) = (&list[..own], &list[own + 1..]);
        let (ahead, behind) = if FORWARD {
            (upper, lower)
        } else {
            (lower, upper)
        };
        for e in ahead {
            queue_into(self.this, e.word as usize - base, e.bits);
        }
        for e in behind {
            queue_into(self.next, e.word as usize - base, e.bits);
        }
        let mine = list[own].bits;
        queue_into(self.this, own_word, mine & own_ahead);
        queue_into(self.next, own_word, mine & own_behind);
        // every entry of a list has a bit (a point lists only words holding its springs)
        behind.len() as u64 | (mine & own_behind)
    }
}

/// `queue[w] |= bits` for a word `w` of the queue's region (see `Sweep::queue_region`).
#[inline(always)]
fn queue_into(queue: &mut [u64], w: usize, bits: u64) {
    debug_assert!(w < queue.len());
    // SAFETY: w is a word of the region `queue` covers, as `SweepOrder::new` built the lists
    unsafe { *queue.get_unchecked_mut(w) |= bits }
}
