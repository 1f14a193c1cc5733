//! The Provot pass's Gauss–Seidel rounds over a fixed sweep order of springs, in place on the
//! positions, with the two halves of a split order on two threads at once.
//!
//! [`SweepOrder::new`] checks, once, everything the rounds' unchecked accesses rely on: every
//! slot's ends are points below the cloth's point count, no point is an end of a constrained slot
//! of both halves, and every word a fix queues lies in the region its word lists say. The rounds
//! then read and write positions and queues without bounds checks (those checks were about 2 % of
//! pinned2's instructions), and [`SweepOrder::sweep`] is sound for any positions and queue.

use std::ops::{ControlFlow, Range};

use glam::DVec3;

use super::upto;
use crate::sim::par;

mod rounds;
use rounds::{Merged, SharedPoints, Slots, Sweep};

/// Words of a round's queue tested at once for being empty (fewer tests than word by word; more
/// than 16 saved nothing).
const SCAN_GROUP: usize = 16;

/// One slot of a sweep order as [`SweepOrder::new`] takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slot {
    /// the spring's ends (an empty slot's are never read)
    pub a: u32,
    pub b: u32,
    /// share of a correction each end takes (0 for an end that does not move)
    pub wa: f64,
    pub wb: f64,
    /// false: an empty slot (no spring, a torn one, or both ends pinned), never checked
    pub constrained: bool,
}

/// The knobs of one [`SweepOrder::sweep`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepParams {
    /// over-relaxation of each correction
    pub over_relax: f64,
    /// Gauss–Seidel sweeps at most
    pub max_sweeps: u32,
    /// count a sweep as one pass over the whole order, halves and band (true: the band's rounds
    /// share the halves' budget), instead of the halves' rounds with the band's on top
    pub whole_sweeps: bool,
}

/// What one [`SweepOrder::sweep`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SweepReport {
    pub sweeps: u32,
    /// spring checks in the rounds (the first check is the caller's)
    pub checks: u64,
    pub fixes: u64,
    /// every queue ran dry: every spring was checked after its ends last moved
    pub converged: bool,
}

/// A slot as the rounds check it: its ends and ((1 + limit + tolerance) · rest)².
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
struct SlotCheck {
    a: u32,
    b: u32,
    tol2: f64,
}

/// A slot as a fix moves it: where it aims, the share of the correction each end takes (0, ½ or
/// 1, exact in f32, so 32 bytes hold a slot) and where its ends' word lists split.
#[derive(Clone, Copy, Debug, Default)]
struct SlotAim {
    target: f64,
    wa: f32,
    wb: f32,
    cuts: [Cuts; 2],
}

const _: () = assert!(std::mem::size_of::<SlotAim>() == 32);

/// Where slot k's word sits in a word list of k (one of its ends' `point_words`, from that
/// point's first entry, or k's merged list): entries `own_first..own` are the words of k's region
/// before k's word, `own` is k's word itself (every end lists its own springs), `own + 1..own_end`
/// the region's words after it; entries before `own_first` and from `own_end` on are other
/// regions' words.
/// What a fix queues from each entry thus depends only on its slot, and costs one OR.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cuts {
    pub own_first: u16,
    pub own: u16,
    pub own_end: u16,
}

/// Some of a point's springs: the bits of word `word` of the sweep order that are its slots.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WordBits {
    pub bits: u64,
    pub word: u32,
}

/// The sweep order with the word lists its fixes queue from, checked when built.
///
/// Fields are private: they are built and checked together in [`SweepOrder::new`], and the
/// rounds index positions and queues through them unchecked.
#[derive(Clone, Debug, Default)]
pub struct SweepOrder {
    points: usize,
    slots: usize,
    /// the left half, right half and band, in 64-slot words, covering the order in turn
    regions: [Range<usize>; 3],
    /// per word, the bits of its constrained slots (a queue is masked with it)
    live: Vec<u64>,
    checks: Vec<SlotCheck>,
    aims: Vec<SlotAim>,
    /// per point, the words of the order holding its constrained slots, ascending (CSR)
    point_words_offsets: Vec<u32>,
    point_words: Vec<WordBits>,
    /// on orders of at most `merged_max` slots, per slot the words of the springs at the ends a
    /// fix of it moves, both ends merged, ascending (CSR), and where its region and own word sit
    slot_words_offsets: Vec<u32>,
    slot_words: Vec<WordBits>,
    slot_cuts: Vec<Cuts>,
    /// the next round's queue, and the band's springs each half queued (one bitset per half, so
    /// they never share a word)
    next_round: Vec<u64>,
    band_from_left: Vec<u64>,
    band_from_right: Vec<u64>,
}

impl SweepOrder {
    /// The order of `slots` over a cloth of `points` points, split into the left half (slots
    /// from 0), the right half (from `starts[0]`) and the band (from `starts[1]`), each starting
    /// on a 64-slot word (`starts[0] == slots.len()`: one region). Orders of one region with at
    /// most `merged_max` slots get per-slot word lists. Tolerances start infinite
    /// ([`SweepOrder::set_bounds`] sets them).
    ///
    /// Panics when a constrained slot names a point outside the cloth, a point is an end of
    /// constrained slots of both halves, or the regions do not start on words in order.
    pub fn new(points: usize, slots: &[Slot], starts: [usize; 2], merged_max: usize) -> Self {
        let n = slots.len();
        let words = n.div_ceil(64);
        let regions = if starts[0] >= n {
            [0..words, words..words, words..words]
        } else {
            assert!(
                starts[0].is_multiple_of(64)
                    && starts[1].is_multiple_of(64)
                    && starts[0] <= starts[1],
                "the regions start on words, in order"
            );
            assert!(starts[1] <= n, "the band starts inside the order");
            [
                0..starts[0] / 64,
                starts[0] / 64..starts[1] / 64,
                starts[1] / 64..words,
            ]
        };
        let live_slots = || (0..n).filter(|&k| slots[k].constrained);
        // every end a point of the cloth; the halves' ends disjoint, so they can run at once
        let mut side = vec![0u8; points];
        for k in live_slots() {
            let s = slots[k];
            assert!(
                (s.a as usize) < points && (s.b as usize) < points,
                "slot {k} names a point past the cloth's {points}"
            );
            let r = regions.iter().position(|r| r.contains(&(k / 64)));
            let mark = match r {
                Some(0) => 1,
                Some(1) => 2,
                _ => continue,
            };
            for p in [s.a as usize, s.b as usize] {
                assert!(
                    side[p] == 0 || side[p] == mark,
                    "point {p} is an end of springs of both halves"
                );
                side[p] = mark;
            }
        }
        let mut live = vec![0u64; words];
        for k in live_slots() {
            live[k / 64] |= 1 << (k % 64);
        }
        // per point, the words of its constrained slots, ascending, merged (CSR)
        let mut at = vec![Vec::new(); points];
        for k in live_slots() {
            for p in [slots[k].a, slots[k].b] {
                at[p as usize].push(k);
            }
        }
        let mut point_words: Vec<WordBits> = Vec::new();
        let mut point_words_offsets = Vec::with_capacity(points + 1);
        point_words_offsets.push(0);
        for ks in &at {
            let start = point_words.len();
            for &k in ks {
                let (word, bit) = ((k / 64) as u32, 1u64 << (k % 64));
                match point_words[start..].last_mut() {
                    Some(last) if last.word == word => last.bits |= bit,
                    _ => point_words.push(WordBits { bits: bit, word }),
                }
            }
            point_words_offsets.push(point_words.len() as u32);
        }
        let mut order = SweepOrder {
            points,
            slots: n,
            regions,
            live,
            point_words_offsets,
            point_words,
            ..SweepOrder::default()
        };
        order.aims = (0..n)
            .map(|k| SlotAim {
                target: 0.0,
                wa: slots[k].wa as f32,
                wb: slots[k].wb as f32,
                cuts: order.cuts(slots, k),
            })
            .collect();
        order.checks = (0..words * 64)
            .map(|k| match slots.get(k) {
                Some(s) if s.constrained => SlotCheck {
                    a: s.a,
                    b: s.b,
                    tol2: f64::INFINITY,
                },
                _ => SlotCheck {
                    tol2: f64::INFINITY,
                    ..SlotCheck::default()
                },
            })
            .collect();
        if n <= merged_max {
            order.build_merged(slots);
        }
        order
    }

    /// Where slot k's region and own word sit in its ends' word lists (none for an empty slot).
    fn cuts(&self, slots: &[Slot], k: usize) -> [Cuts; 2] {
        if !slots[k].constrained {
            return [Cuts::default(); 2];
        }
        let mut cuts = [Cuts::default(); 2];
        for (end, p) in [slots[k].a, slots[k].b].into_iter().enumerate() {
            let list = self.point_list(p as usize);
            cuts[end] = self.cut(list, k);
            let own = list.get(cuts[end].own as usize).map(|e| e.word as usize);
            assert_eq!(own, Some(k / 64), "slot {k}'s own word");
        }
        cuts
    }

    /// Where slot k's region and own word sit in `list` (ascending by word), one of k's lists.
    fn cut(&self, list: &[WordBits], k: usize) -> Cuts {
        let index = |w: usize| {
            let i = list.partition_point(|e| (e.word as usize) < w);
            u16::try_from(i).expect("under 65,536 words in a list")
        };
        let region = self.region_of(k / 64);
        Cuts {
            own_first: index(region.start),
            own: index(k / 64),
            own_end: index(region.end),
        }
    }

    /// The region holding word `w` (every word of the order is in one).
    fn region_of(&self, w: usize) -> Range<usize> {
        let r = self.regions.iter().find(|r| r.contains(&w));
        r.expect("a slot is in a region").clone()
    }

    /// The per-slot word lists: for slot k the entries of the word lists of the ends a fix of k
    /// moves (a pinned end does not move), merged by word, so a word both ends have springs in
    /// (most: their neighbours' springs lie in the same rows and families) is ORed once. Large
    /// orders keep only the per-end lists: at 256² these would take ~90 MB (230 bytes a slot).
    fn build_merged(&mut self, slots: &[Slot]) {
        let mut offsets = vec![0u32];
        let (mut words, mut cuts) = (Vec::new(), Vec::with_capacity(slots.len()));
        for (k, s) in slots.iter().enumerate() {
            let start = words.len();
            if s.constrained {
                let none: &[WordBits] = &[];
                let a = if s.wa != 0.0 {
                    self.point_list(s.a as usize)
                } else {
                    none
                };
                let b = if s.wb != 0.0 {
                    self.point_list(s.b as usize)
                } else {
                    none
                };
                merge_words(a, b, &mut words);
            }
            let mine: &[WordBits] = &words[start..];
            let cut = self.cut(mine, k);
            let own_ok = mine
                .get(cut.own as usize)
                .is_some_and(|e| e.word as usize == k / 64);
            assert!(!s.constrained || own_ok, "slot {k} lists its own word");
            cuts.push(cut);
            offsets.push(words.len() as u32);
        }
        (self.slot_words_offsets, self.slot_words, self.slot_cuts) = (offsets, words, cuts);
    }

    /// Point `p`'s word list.
    pub(crate) fn point_list(&self, p: usize) -> &[WordBits] {
        let o = &self.point_words_offsets;
        &self.point_words[o[p] as usize..o[p + 1] as usize]
    }

    /// Sets each slot's bound ((1 + limit + tolerance) · rest)² and target (1 + limit − slack) ·
    /// rest; an empty slot's bound stays infinite.
    pub fn set_bounds(&mut self, tol2: &[f64], target: &[f64]) {
        assert!(tol2.len() == self.slots && target.len() == self.slots);
        for k in upto(self.slots) {
            if self.live[k / 64] >> (k % 64) & 1 == 1 {
                self.checks[k].tol2 = tol2[k];
            }
            self.aims[k].target = target[k];
        }
    }

    /// Where slot k's region and own word sit in its ends' word lists.
    #[cfg(test)]
    pub(crate) fn cuts_of(&self, k: usize) -> [Cuts; 2] {
        self.aims[k].cuts
    }

    /// Slot k's merged word list and where its region and own word sit in it (None: not
    /// merged).
    #[cfg(test)]
    pub(crate) fn slot_list(&self, k: usize) -> Option<(&[WordBits], Cuts)> {
        let o = &self.slot_words_offsets;
        (!self.slot_cuts.is_empty()).then(|| {
            let list = &self.slot_words[o[k] as usize..o[k + 1] as usize];
            (list, self.slot_cuts[k])
        })
    }

    /// Calls `f(k)` for each constrained slot k over its bound after a [`SweepOrder::sweep`]
    /// that `queue` was given to, ascending, until `f` breaks. Only the slots still queued can be
    /// (every other slot was checked within its bound after its ends last moved), so only those
    /// are checked.
    ///
    /// Panics when `pos` is not the order's cloth or `queue` is not [`SweepOrder::words`] long.
    pub fn for_each_left_over(
        &self,
        pos: &[DVec3],
        queue: &[u64],
        mut f: impl FnMut(usize) -> ControlFlow<()>,
    ) {
        assert_eq!(pos.len(), self.points, "the positions of the order's cloth");
        assert_eq!(queue.len(), self.words(), "a queue of the order's words");
        let band = self.regions[2].start;
        for (w, (&q, &next)) in queue.iter().zip(&self.next_round).enumerate() {
            let from_band = match w.checked_sub(band) {
                Some(i) => self.band_from_left[i] | self.band_from_right[i],
                None => 0,
            };
            let mut bits = (q | next | from_band) & self.live[w];
            while bits != 0 {
                let k = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let c = self.checks[k];
                if pos[c.b as usize].distance_squared(pos[c.a as usize]) > c.tol2 && f(k).is_break()
                {
                    return;
                }
            }
        }
    }

    /// Words of the order (the length of a queue).
    pub fn words(&self) -> usize {
        self.slots.div_ceil(64)
    }

    /// The regions in words: left, right, band.
    pub fn regions(&self) -> &[Range<usize>; 3] {
        &self.regions
    }

    /// Gauss–Seidel rounds on `pos` from the slots queued in `queue` (one bit per slot, bits of
    /// empty slots ignored) until none fixes anything or the budget is spent.
    ///
    /// Each region (the two halves, then the band between them) sweeps its own queue to
    /// convergence, starting forward. A fix queues the springs at the points it moved: those of
    /// its own region still ahead in this round's order join this round (so a first round does
    /// exactly what a full sweep would), those behind wait for the next round, which runs the
    /// other way, and those of another region wait for that region's turn. The halves move
    /// disjoint points and queue into disjoint words, so they run at once on two threads and in
    /// turn on one, with the same result; then the band, whose fixes may queue springs of the
    /// halves again. `queue` is empty when this returns converged.
    ///
    /// Panics when `pos` is not the cloth the order was built for or `queue` is not
    /// [`SweepOrder::words`] long.
    pub fn sweep(&mut self, pos: &mut [DVec3], queue: &mut [u64], p: SweepParams) -> SweepReport {
        assert_eq!(pos.len(), self.points, "the positions of the order's cloth");
        assert_eq!(queue.len(), self.words(), "a queue of the order's words");
        for (q, l) in queue.iter_mut().zip(&self.live) {
            *q &= l;
        }
        let words = queue.len();
        let [left, right, band] = self.regions.clone();
        let (next_round, band_from_left, band_from_right) = (
            &mut self.next_round,
            &mut self.band_from_left,
            &mut self.band_from_right,
        );
        next_round.clear();
        next_round.resize(words, 0);
        for pend in [&mut *band_from_left, &mut *band_from_right] {
            pend.clear();
            pend.resize(band.len(), 0);
        }
        let slots = Slots {
            checks: &self.checks,
            aims: &self.aims,
            over_relax: p.over_relax,
            offsets: &self.point_words_offsets,
            words: &self.point_words,
            merged: (!self.slot_cuts.is_empty()).then_some(Merged {
                offsets: &self.slot_words_offsets,
                words: &self.slot_words,
                cuts: &self.slot_cuts,
                split: !(right.is_empty() && band.is_empty()),
            }),
        };
        let parallel = !right.is_empty() && rayon::current_num_threads() > 1;
        let points = SharedPoints::new(pos);
        let mut report = SweepReport::default();
        let max = p.max_sweeps;
        report.converged = loop {
            let budget = max.saturating_sub(report.sweeps);
            let (this_lr, this_band) = queue.split_at_mut(band.start);
            let (next_lr, next_band) = next_round.split_at_mut(band.start);
            // the halves
            let (this_l, this_r) = this_lr.split_at_mut(right.start);
            let (next_l, next_r) = next_lr.split_at_mut(right.start);
            let mut l = Sweep::new(
                &slots,
                left.start,
                this_l,
                next_l,
                band.start,
                band_from_left,
            );
            let mut r = Sweep::new(
                &slots,
                right.start,
                this_r,
                next_r,
                band.start,
                band_from_right,
            );
            let (dl, dr) = if parallel {
                par::join(|| l.converge(points, budget), || r.converge(points, budget))
            } else {
                (l.converge(points, budget), r.converge(points, budget))
            };
            report.fixes += l.fixes + r.fixes;
            report.checks += l.checks + r.checks;
            let halves = dl.0.max(dr.0);
            let halves_done = dl.1 && dr.1;
            if !halves_done && !p.whole_sweeps {
                report.sweeps += halves;
                break false;
            }
            // the band, with what the halves queued for it
            for w in 0..band.len() {
                this_band[w] |= band_from_left[w] | band_from_right[w];
                (band_from_left[w], band_from_right[w]) = (0, 0);
            }
            let mut scratch = [];
            let out: &mut [u64] = if band.is_empty() {
                &mut scratch
            } else {
                this_lr
            };
            let mut b = Sweep::new(&slots, band.start, this_band, next_band, 0, out);
            // whole sweeps: the band's rounds are the same sweeps as the halves'
            let band_budget = match p.whole_sweeps {
                true => budget,
                false => max.saturating_sub(report.sweeps + halves),
            };
            let db = b.converge(points, band_budget);
            report.fixes += b.fixes;
            report.checks += b.checks;
            report.sweeps += match p.whole_sweeps {
                true => halves.max(db.0),
                false => halves + db.0,
            };
            if !(halves_done && db.1) {
                break false;
            }
            if queue[..band.start].iter().all(|&w| w == 0) {
                break true;
            }
        };
        report
    }
}

/// Merges two word lists, each ascending by word, into `out`, ORing the bits of a shared word.
fn merge_words(a: &[WordBits], b: &[WordBits], out: &mut Vec<WordBits>) {
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let e = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x.word == y.word => {
                (i, j) = (i + 1, j + 1);
                WordBits {
                    bits: x.bits | y.bits,
                    word: x.word,
                }
            }
            (Some(x), Some(y)) if x.word < y.word => {
                i += 1;
                *x
            }
            (Some(x), None) => {
                i += 1;
                *x
            }
            (_, Some(y)) => {
                j += 1;
                *y
            }
            (None, None) => unreachable!(),
        };
        out.push(e);
    }
}

#[cfg(test)]
mod tests;
