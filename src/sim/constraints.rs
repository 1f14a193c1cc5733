//! Provot's constraint pass (SIGGRAPH 1995): no spring longer than (1 + limit) · rest, guaranteed
//! after every step.
//!
//! A heavy cloth hanging from a few pins puts nearly every spring on its limit, and Gauss–Seidel
//! projections crawl there: the constraints are nearly redundant (a bending spring is implied by
//! its two structural springs, at uniform stretch shear and structural springs meet
//! tangentially), and a sagging chain needs many sweeps to be pulled back up. The pass has two
//! parts:
//!
//! 1. **Gauss–Seidel sweeps**, alternately forward and backward, run as a worklist: a first check
//!    of every spring (squared lengths, a vector loop over x/y/z copies of the positions) queues
//!    the springs over the bound, and later checks visit only the springs at points that moved
//!    (`Provot::sweeps` below), in sweep order, so they do exactly what full sweeps would at the
//!    cost of what they fix: on pinned2/pinned4 (2 s) about 1.5–1.7 full sweeps' worth of spring
//!    checks per step, for the 26–30 sweeps a step still needs on average. On `build_cloth`'s
//!    grid (from [`SPLIT_MIN_POINTS`]) the order is the left half of the columns, the right
//!    half, then the band of springs that cross between them; each half sweeps to convergence on
//!    its own (they share no point, so on two threads they run at once, on one in turn, with the
//!    same bits), then the band, and again while the band's fixes queue springs of the halves
//!    (on pinned2 about 1.1 such rounds a step, the band's share of the fixes under 1 %). Within
//!    a region the order is row by row, family by family, so the first check runs over
//!    contiguous slots. Only springs beyond the tolerance are touched, so the bound holds exactly
//!    when every queue runs dry. Corrections aim [`SLACK`] below the limit and are over-relaxed
//!    by [`OVER_RELAX`]. This departs from PHYSICS.md, which shortens a spring to the limit
//!    exactly: a spring left on its limit is stretched over it again by the next step's gravity,
//!    and on the tangent constraints of a hanging cloth plain projections converge slowly.
//!    Measured on pinned2 (2 s, spring checks per step against these constants): no
//!    over-relaxation 1.2×, no slack 2.5×, neither (PHYSICS.md's projection) 4.2×, and 5× the
//!    sweeps. Ordering the sweep by rest distance from the pins (outward first) instead was
//!    measured too: 22–25 sweeps a step instead of 30 on pinned2, but the same spring checks and
//!    fixes (±3 %), so no faster.
//! 2. **A guaranteed finish.** The feasible set F = ∩ {|pa − pb| ≤ (1 + limit + tol) · rest} is
//!    convex, and the start-of-step positions x0 (`cloth.prev`, which every integrator sets) are
//!    in it: the previous step ended in F, a cloth at rest is in F, and a tear only drops a
//!    constraint. If the sweeps stop at their cap with x1 ∉ F, the positions x0 + t (x1 − x0) are
//!    in F for t the smallest root over violated springs of |d0 + t (d1 − d0)| = L (each spring's
//!    feasible t is an interval containing 0). One exact pass, so the bound always holds; it is
//!    reported as a fallback with its t (it takes back part of the step's motion, so the cap is
//!    set well above what the labs need). Only when x0 itself is outside F (the limit was
//!    lowered live, or positions were edited between steps) is the bound not met: a cap hit.
//!
//! Within a region the sweeps are sequential (a colour-parallel order propagates corrections two
//! springs per sweep); the two halves, and the per-point and per-slot loops (copies, first
//! check), run on two threads when there are two, and every result stays identical on any
//! thread count.

use glam::DVec3;

use crate::sim::{par, Cloth};

use crate::sim::kernels::provot as kernels;

/// The grid's family offsets ([`crate::sim::grid::FAMILY_STEP`]) as signed pairs.
const FAMILY_STEPS: [(i64, i64); crate::sim::grid::FAMILIES] = {
    let mut out = [(0, 0); crate::sim::grid::FAMILIES];
    let mut f = 0;
    while f < out.len() {
        let (dx, dy) = crate::sim::grid::FAMILY_STEP[f];
        out[f] = (dx as i64, dy as i64);
        f += 1;
    }
    out
};

/// After every step no spring's strain exceeds the limit by more than this (unless a cap hit is
/// reported). Springs within it are left alone by the sweeps.
pub const GUARANTEED_TOLERANCE: f64 = 1e-4;

/// A corrected spring ends this strain below its limit.
pub const SLACK: f64 = 1e-3;

/// Over-relaxation of each correction (successive over-relaxation of the projections).
pub const OVER_RELAX: f64 = 1.5;

/// Gauss–Seidel sweeps per step at most before the exact fallback finishes the pass (a round of
/// the two halves counts once, the band's rounds on top). The worst step of a 2 s pinned4 run
/// needs about 860 (370 before the split into halves: the same checks and fixes, but the band's
/// rounds add up); later sweeps touch only a handful of springs, so a high cap costs little and
/// keeps the fallback (which takes back motion) for real trouble.
pub const MAX_SWEEPS: u32 = 2000;

/// Words of a round's queue tested at once for being empty (fewer tests than word by word; more
/// than 16 saved nothing).
const SCAN_GROUP: usize = 16;

/// The knobs of the pass, defaulting to the constants above (kept as data so they can be measured
/// against each other).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProvotParams {
    pub over_relax: f64,
    pub slack: f64,
    pub max_sweeps: u32,
}

impl Default for ProvotParams {
    fn default() -> Self {
        ProvotParams {
            over_relax: OVER_RELAX,
            slack: SLACK,
            max_sweeps: MAX_SWEEPS,
        }
    }
}

/// What one Provot pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProvotReport {
    /// Gauss–Seidel sweeps, the last one being the one that found nothing to fix when converged
    pub sweeps: u32,
    /// largest strain over the limit left after a fallback (0 when the sweeps met the bound)
    pub max_excess: f64,
    /// the bound holds at the end (false only when the start-of-step positions were outside it)
    pub converged: bool,
    /// the blend factor t of the exact fallback, when the sweeps hit their cap
    pub fallback: Option<f64>,
    /// spring checks done (a full sweep checks every constrained spring once)
    pub spring_checks: u64,
    /// springs found beyond the bound and shortened
    pub fixes: u64,
}

/// The constrained springs in sweep order, cached between steps for one cloth and limit.
///
/// On `build_cloth`'s grid the sweep order goes row by row, and within a row family by family
/// (structural x, y, shear ↘, ↙, bending x, y), so each family's springs of a row are one
/// [`Run`] of consecutive points: the first check of every spring is then a contiguous loop over
/// x/y/z copies. Slots of a run whose spring is torn, missing or pinned at both ends stay in the
/// order with an infinite bound (never checked over, never fixed, never queued). Any other spring
/// set is swept in grid order (or index order) and checked one spring at a time.
#[derive(Clone, Debug, Default)]
pub struct Provot {
    pub params: ProvotParams,
    /// what the latest [`Provot::run`] did
    pub last: ProvotReport,
    key: Option<CacheKey>,
    limit: f64,
    /// the sweep order's slots: ends, and the Springs index (u32::MAX: a slot without a
    /// constrained spring)
    a: Vec<u32>,
    b: Vec<u32>,
    spring: Vec<u32>,
    /// share of a correction each end takes (0.5 / 0.5, or all of it on the free end)
    wa: Vec<f64>,
    wb: Vec<f64>,
    rest: Vec<f64>,
    /// ((1 + limit + tolerance) · rest)²: longer is fixed, and the bound fails (∞ for an empty
    /// slot)
    tol2: Vec<f64>,
    /// (1 + limit − slack) · rest, where a fix aims
    target: Vec<f64>,
    /// constrained springs (the slots with a finite bound)
    constrained: usize,
    /// one past the largest point a slot names (the rounds index positions unchecked below it)
    ends_below: usize,
    /// the sweep order as runs of consecutive points (empty: checked spring by spring)
    runs: Vec<kernels::Run>,
    /// the left half, right half and band of the sweep order, in 64-slot words (see
    /// `grid_runs`; one region and two empty ones off the grid or on small grids)
    regions: [std::ops::Range<usize>; 3],
    /// x/y/z copies of the positions for the vector loops, and their per-slot flags
    xyz: [Vec<f64>; 3],
    flags: Vec<u8>,
    /// where the first check writes bits (AVX2), the upper half's on two threads
    upper_round: Vec<u64>,
    /// the swept positions while the fallback blends
    x1: Vec<DVec3>,
    /// per slot, what a round's check reads, packed so one cache line serves a check (padded
    /// with empty slots to whole words)
    checks: Vec<SlotCheck>,
    /// per slot, what a fix reads besides
    aims: Vec<SlotAim>,
    /// per slot, where its ends' words split (`SlotAim::cuts`; kept apart as the limit rebuilds
    /// `aims`)
    cuts_of: Vec<[Cuts; 2]>,
    /// per point, the words of the sweep order holding its constrained springs, ascending, with
    /// those springs' bits (CSR): a fix queues a word at a time
    point_words_offsets: Vec<u32>,
    point_words: Vec<WordBits>,
    /// on one-region orders of at most [`MERGED_MAX_SLOTS`] slots, per slot the words of the
    /// springs at the ends a fix of it moves, both ends merged, ascending (CSR), and where its
    /// own word sits in that list: a fix then ORs each word once (see `build_merged`)
    slot_words_offsets: Vec<u32>,
    slot_words: Vec<WordBits>,
    slot_own: Vec<u16>,
    /// the worklist: bitsets over the slots to check in this round and in the next
    this_round: Vec<u64>,
    next_round: Vec<u64>,
    /// the band's springs the halves queued (one bitset per half, so they never share a word)
    band_from_left: Vec<u64>,
    band_from_right: Vec<u64>,
    fixes: u64,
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

/// Where slot k's word sits in the word list of one of its ends (`point_words`, from that
/// point's first entry): entries `own_first..own` are the words of k's region before k's word,
/// `own` is k's word itself (every end lists its own springs), `own + 1..own_end` the region's
/// words after it; entries before `own_first` and from `own_end` on are other regions' words.
/// What a fix queues from each entry thus depends only on its slot, and costs one OR.
#[derive(Clone, Copy, Debug, Default)]
struct Cuts {
    own_first: u16,
    own: u16,
    own_end: u16,
}

/// Some of a point's springs: the bits of word `word` of the sweep order that are its slots.
#[derive(Clone, Copy, Debug, Default)]
struct WordBits {
    bits: u64,
    word: u32,
}

/// What the cached springs were built from; a change rebuilds them.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CacheKey {
    nx: usize,
    ny: usize,
    springs: usize,
    /// `Springs::alive_revision`
    alive: u64,
    pins: usize,
    pin_hash: u64,
    rest_probe: [u64; 2],
}

impl CacheKey {
    fn of(cloth: &Cloth) -> CacheKey {
        let s = &cloth.springs;
        // eight pin flags at a time (this runs every step): a count and a hash of where they are
        let (mut pins, mut pin_hash) = (0, 0u64);
        let flags: &[u8] = bytemuck::cast_slice(&cloth.pinned);
        for (w, eight) in flags.chunks(8).enumerate() {
            // flag i in byte i (a short last chunk padded with zeros): one load, not a shift per flag
            let mut bytes = [0u8; 8];
            bytes[..eight.len()].copy_from_slice(eight);
            let word = u64::from_le_bytes(bytes);
            if word != 0 {
                pins += word.count_ones() as usize;
                pin_hash =
                    pin_hash.rotate_left(7) ^ (word ^ w as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            }
        }
        let probe = |k: Option<&f64>| k.map_or(0, |r| r.to_bits());
        CacheKey {
            nx: cloth.nx,
            ny: cloth.ny,
            springs: s.len(),
            alive: s.alive_revision(),
            pins,
            pin_hash,
            rest_probe: [probe(s.rest().first()), probe(s.rest().last())],
        }
    }
}

/// The grid families in the order a row sweeps them: (di, dj) from the `b` end to the `a` end.

/// Orders of one region with at most this many slots get per-slot word lists
/// (`Provot::build_merged`): 6 × [`SPLIT_MIN_POINTS`], so every grid that is not split (about
/// 230 bytes a slot: 2.7 MB more peak memory on pinned2's 50², 5.6 MB at 63 × 64).
pub const MERGED_MAX_SLOTS: usize = 6 * SPLIT_MIN_POINTS;

/// From this many points on, a grid is swept as two halves and the band between them, the halves
/// on two threads when there are two (below it, one region: the band's extra rounds would cost
/// more than the halves save).
pub const SPLIT_MIN_POINTS: usize = 4096;

/// Which part of a split grid a region of the sweep order is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Part {
    /// columns left of the split: both ends at i < c
    Left,
    /// both ends at i ≥ c
    Right,
    /// one end on each side
    Band,
}

/// The sweep order of a grid: the left half, the right half, the band (each starting on a
/// 64-slot word, the slots between them empty), and within each, row by row and family by family
/// over the points whose spring lies in it. Returns the runs with their families, and the
/// regions' first slots (right, band) and the total.
fn grid_runs(nx: usize, ny: usize, present: [bool; 6]) -> (Vec<(kernels::Run, u8)>, [usize; 3]) {
    let split = nx * ny >= SPLIT_MIN_POINTS && nx >= 8;
    let c = if split { nx / 2 } else { nx } as i64;
    let mut runs = Vec::new();
    let mut first = 0usize;
    let mut starts = [0usize; 3];
    for (r, part) in [Part::Left, Part::Right, Part::Band]
        .into_iter()
        .enumerate()
    {
        if r > 0 {
            first = first.next_multiple_of(64);
            starts[r - 1] = first;
        }
        for j in 0..ny {
            for (f, &(di, dj)) in FAMILY_STEPS.iter().enumerate() {
                if !present[f] || (j as i64) < dj {
                    continue;
                }
                // a = (i, j), b = (i − di, j − dj) on the grid; the part cuts the range of i
                let (mut lo, mut hi) = (di.max(0), nx as i64 + di.min(0));
                match part {
                    Part::Left => hi = hi.min(c + di.min(0)),
                    Part::Right => lo = lo.max(c + di.max(0)),
                    Part::Band => (lo, hi) = (lo.max(c + di.min(0)), hi.min(c + di.max(0))),
                }
                if hi <= lo {
                    continue;
                }
                let run = kernels::Run {
                    first: first as u32,
                    len: (hi - lo) as u32,
                    a: (j as i64 * nx as i64 + lo) as u32,
                    offset: (dj * nx as i64 + di) as u32,
                };
                runs.push((run, f as u8));
                first += (hi - lo) as usize;
            }
        }
    }
    starts[2] = first;
    (runs, starts)
}

/// The grid sweep order (`grid_runs`) and for each of its slots the spring there (u32::MAX for
/// none), when every spring is a grid spring with its `a` end the later point and no two share a
/// slot.
fn grid_slots(cloth: &Cloth) -> Option<(Vec<kernels::Run>, [usize; 3], Vec<u32>)> {
    let (nx, ny, s) = (cloth.nx, cloth.ny, &cloth.springs);
    let n = nx * ny;
    let mut family = vec![0u8; s.len()];
    let mut present = [false; 6];
    for k in 0..s.len() {
        let (a, b) = (s.a()[k] as usize, s.b()[k] as usize);
        let (da, db) = ((a % nx, a / nx), (b % nx, b / nx));
        let d = (da.0 as i64 - db.0 as i64, da.1 as i64 - db.1 as i64);
        let f = FAMILY_STEPS.iter().position(|&f| f == d)?;
        family[k] = f as u8;
        present[f] = true;
    }
    let (runs, starts) = grid_runs(nx, ny, present);
    // the slot of (family, a end)
    let mut slot_of = vec![u32::MAX; 6 * n];
    for &(run, f) in &runs {
        for i in 0..run.len {
            slot_of[f as usize * n + (run.a + i) as usize] = run.first + i;
        }
    }
    let mut slots = vec![u32::MAX; starts[2]];
    for k in 0..s.len() {
        let slot = slot_of[family[k] as usize * n + s.a()[k] as usize];
        if slot == u32::MAX || slots[slot as usize] != u32::MAX {
            return None;
        }
        slots[slot as usize] = k as u32;
    }
    Some((runs.into_iter().map(|(r, _)| r).collect(), starts, slots))
}

impl Provot {
    pub fn new(params: ProvotParams) -> Provot {
        Provot {
            params,
            ..Provot::default()
        }
    }

    /// Rebuilds the cached springs if the cloth's springs, pins or the limit changed since the
    /// last call.
    fn refresh(&mut self, cloth: &Cloth, limit: f64) {
        let key = CacheKey::of(cloth);
        if self.key != Some(key) {
            self.build_springs(cloth);
            self.key = Some(key);
            self.limit = f64::NAN;
        }
        if self.limit.to_bits() != limit.to_bits() {
            let (hi, aim) = (
                1.0 + limit + GUARANTEED_TOLERANCE,
                1.0 + limit - self.params.slack,
            );
            let live = |k: usize| self.spring[k] != u32::MAX;
            self.tol2 = (0..self.rest.len())
                .map(|k| {
                    let r = self.rest[k];
                    if live(k) {
                        (hi * r) * (hi * r)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            self.target = self.rest.iter().map(|r| aim * r).collect();
            // the rounds' packed copies (empty slots up to a whole word: never over the bound)
            let words = self.a.len().div_ceil(64);
            self.checks = (0..words * 64)
                .map(|k| match k < self.a.len() {
                    true => SlotCheck {
                        a: self.a[k],
                        b: self.b[k],
                        tol2: self.tol2[k],
                    },
                    false => SlotCheck {
                        tol2: f64::INFINITY,
                        ..SlotCheck::default()
                    },
                })
                .collect();
            self.aims = (0..self.a.len())
                .map(|k| SlotAim {
                    target: self.target[k],
                    wa: self.wa[k] as f32,
                    wb: self.wb[k] as f32,
                    cuts: self.cuts_of[k],
                })
                .collect();
            self.limit = limit;
        }
    }

    fn build_springs(&mut self, cloth: &Cloth) {
        let s = &cloth.springs;
        let (runs, starts, slots) = match grid_slots(cloth) {
            Some(grid) => grid,
            None => {
                let order = if s.grid_order().len() == s.len() {
                    s.grid_order().to_vec()
                } else {
                    (0..s.len() as u32).collect()
                };
                (Vec::new(), [order.len(); 3], order)
            }
        };
        // regions in words (each starts on a word, see `grid_runs`)
        let words = slots.len().div_ceil(64);
        self.regions = if starts[0] >= slots.len() {
            // one region: nothing on the right or in the band
            [0..words, words..words, words..words]
        } else {
            [
                0..starts[0] / 64,
                starts[0] / 64..starts[1] / 64,
                starts[1] / 64..words,
            ]
        };
        self.runs = runs;
        for v in [&mut self.a, &mut self.b, &mut self.spring] {
            v.clear();
        }
        (self.wa.clear(), self.wb.clear(), self.rest.clear());
        self.flags.clear();
        // the ends of each slot of a run (slots between regions keep (0, 0))
        let mut ends = vec![(0u32, 0u32); slots.len()];
        for r in &self.runs {
            for i in 0..r.len {
                ends[(r.first + i) as usize] = (r.a + i, r.a + i - r.offset);
            }
        }
        for (slot, &k) in slots.iter().enumerate() {
            let constrained = k != u32::MAX && {
                let k = k as usize;
                let (pa, pb) = (
                    cloth.pinned[s.a()[k] as usize],
                    cloth.pinned[s.b()[k] as usize],
                );
                s.alive()[k] && !(pa && pb)
            };
            if !constrained {
                // an empty slot: kept so the runs stay contiguous
                let (a, b) = ends[slot];
                (self.a.push(a), self.b.push(b), self.spring.push(u32::MAX));
                (self.wa.push(0.0), self.wb.push(0.0), self.rest.push(0.0));
                continue;
            }
            let k = k as usize;
            let (a, b) = (s.a()[k], s.b()[k]);
            debug_assert!(self.runs.is_empty() || ends[slot] == (a, b));
            let (wa, wb) = match (cloth.pinned[a as usize], cloth.pinned[b as usize]) {
                (false, false) => (0.5, 0.5),
                (true, _) => (0.0, 1.0),
                (_, true) => (1.0, 0.0),
            };
            (self.a.push(a), self.b.push(b), self.spring.push(k as u32));
            (
                self.wa.push(wa),
                self.wb.push(wb),
                self.rest.push(s.rest()[k]),
            );
        }
        self.constrained = self.spring.iter().filter(|&&k| k != u32::MAX).count();
        // per point, the words of its constrained slots, ascending, merged (CSR)
        let n = cloth.point_count();
        let mut at = vec![Vec::new(); n];
        for k in (0..self.a.len()).filter(|&k| self.spring[k] != u32::MAX) {
            for p in [self.a[k], self.b[k]] {
                at[p as usize].push(k);
            }
        }
        self.point_words.clear();
        self.point_words_offsets.clear();
        self.point_words_offsets.push(0);
        for slots in &at {
            let start = self.point_words.len();
            for &k in slots {
                let (word, bit) = ((k / 64) as u32, 1u64 << (k % 64));
                match self.point_words[start..].last_mut() {
                    Some(last) if last.word == word => last.bits |= bit,
                    _ => self.point_words.push(WordBits { bits: bit, word }),
                }
            }
            self.point_words_offsets.push(self.point_words.len() as u32);
        }
        // per slot and end, where its region and its own word sit in the end's list
        let region_of = |w: u32| {
            let r = self.regions.iter().find(|r| r.contains(&(w as usize)));
            r.expect("a constrained slot is in a region")
        };
        self.ends_below = self
            .a
            .iter()
            .chain(&self.b)
            .map(|&p| p as usize + 1)
            .max()
            .unwrap_or(0);
        self.cuts_of = vec![[Cuts::default(); 2]; self.a.len()];
        for k in (0..self.a.len()).filter(|&k| self.spring[k] != u32::MAX) {
            let word = (k / 64) as u32;
            let region = region_of(word);
            for (end, p) in [self.a[k], self.b[k]].into_iter().enumerate() {
                let p = p as usize;
                let list = &self.point_words[self.point_words_offsets[p] as usize
                    ..self.point_words_offsets[p + 1] as usize];
                let index = |w: usize| {
                    let i = list.partition_point(|e| (e.word as usize) < w);
                    u16::try_from(i).expect("under 65,536 words at a point")
                };
                let own = index(word as usize);
                debug_assert_eq!(list[own as usize].word, word);
                self.cuts_of[k][end] = Cuts {
                    own_first: index(region.start),
                    own,
                    own_end: index(region.end),
                };
            }
        }
        self.build_merged();
    }

    /// The per-slot word lists, where the order is one region of at most [`MERGED_MAX_SLOTS`]
    /// slots (else none): for slot k the entries of the word lists of the ends a fix of k moves
    /// (a pinned end's springs are not queued, as it does not move), merged by word. Where both
    /// ends have springs in one word, which is most words (their neighbours' springs lie in the
    /// same rows and families), the fix ORs it once instead of twice, from one list. Split grids
    /// keep only the per-end lists: at 256² these would take ~90 MB (230 bytes a slot).
    fn build_merged(&mut self) {
        self.slot_words_offsets.clear();
        self.slot_words.clear();
        self.slot_own.clear();
        let one_region = self.regions[1].is_empty() && self.regions[2].is_empty();
        if !one_region || self.a.len() > MERGED_MAX_SLOTS {
            return;
        }
        let list = |p: u32| {
            let p = p as usize;
            &self.point_words
                [self.point_words_offsets[p] as usize..self.point_words_offsets[p + 1] as usize]
        };
        self.slot_words_offsets.push(0);
        for k in 0..self.a.len() {
            let start = self.slot_words.len();
            if self.spring[k] != u32::MAX {
                let none: &[WordBits] = &[];
                let a = if self.wa[k] != 0.0 {
                    list(self.a[k])
                } else {
                    none
                };
                let b = if self.wb[k] != 0.0 {
                    list(self.b[k])
                } else {
                    none
                };
                // both ascending by word: merge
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
                    self.slot_words.push(e);
                }
            }
            let mine = &self.slot_words[start..];
            let own = mine.partition_point(|e| (e.word as usize) < k / 64);
            debug_assert!(self.spring[k] == u32::MAX || mine[own].word as usize == k / 64);
            self.slot_own
                .push(u16::try_from(own).expect("under 65,536 words at a slot"));
            self.slot_words_offsets.push(self.slot_words.len() as u32);
        }
    }

    /// Runs the pass on `cloth`, taking `cloth.prev` as the start-of-step positions.
    pub fn run(&mut self, cloth: &mut Cloth, limit: f64) -> ProvotReport {
        self.refresh(cloth, limit);
        let mut report = ProvotReport::default();
        self.first_check(&mut cloth.pos, &mut report);
        let swept = self.sweeps(&mut cloth.pos, &mut report);
        report.fixes = self.fixes;
        if swept {
            report.converged = true;
            self.last = report;
            return report;
        }
        // the cap: blend back towards the start of the step, which is inside the bound
        let t = self.fallback(cloth);
        report.fallback = t;
        report.max_excess = self.excess(&cloth.pos);
        report.converged = report.max_excess <= GUARANTEED_TOLERANCE;
        self.last = report;
        report
    }

    /// The first check of every slot into `this_round`: over x/y/z copies of the positions where
    /// the order is in runs, else spring by spring.
    fn first_check(&mut self, pos: &mut [DVec3], report: &mut ProvotReport) {
        let words = self.a.len().div_ceil(64);
        self.this_round.clear();
        self.this_round.resize(words, 0);
        report.spring_checks = self.constrained as u64;
        if self.runs.is_empty() {
            for k in 0..self.a.len() {
                let (a, b) = (self.a[k] as usize, self.b[k] as usize);
                if pos[b].distance_squared(pos[a]) > self.tol2[k] {
                    self.this_round[k / 64] |= 1 << (k % 64);
                }
            }
            return;
        }
        let n = pos.len();
        // on two threads: each half of the points, then each half of the runs (every point and
        // every slot is computed by one call of the same code, so the bits do not depend on it)
        let parallel = !self.regions[1].is_empty() && rayon::current_num_threads() > 1;
        let half = if parallel { n / 2 } else { n };
        for v in &mut self.xyz {
            v.resize(n, 0.0);
        }
        let [x, y, z] = &mut self.xyz;
        let (x0, x1) = x.split_at_mut(half);
        let (y0, y1) = y.split_at_mut(half);
        let (z0, z1) = z.split_at_mut(half);
        let (p0, p1) = pos.split_at_mut(half);
        if parallel {
            par::join(
                || kernels::split(p0, [x0, y0, z0]),
                || kernels::split(p1, [x1, y1, z1]),
            );
        } else {
            kernels::split(p0, [x0, y0, z0]);
        }
        let [x, y, z] = &self.xyz;
        let total = self.runs.last().map_or(0, |r| r.first + r.len) as usize;
        let mid = if parallel {
            self.runs
                .partition_point(|r| (r.first as usize) < total / 2)
        } else {
            self.runs.len()
        };
        let split_slot = self.runs.get(mid).map_or(total, |r| r.first as usize);
        let tol2 = &self.tol2;
        let (r0, r1) = self.runs.split_at(mid);
        #[cfg(target_arch = "x86_64")]
        if crate::sim::kernels::vector::widest_is_avx2() {
            let round = &mut self.this_round;
            if parallel {
                // the halves' bits meet inside a word: one bitset each, then ORed
                let upper = &mut self.upper_round;
                upper.clear();
                upper.resize(words, 0);
                par::join(
                    || kernels::over_limit_bits([x, y, z], r0, tol2, round),
                    || kernels::over_limit_bits([x, y, z], r1, tol2, upper),
                );
                for (w, u) in round.iter_mut().zip(upper.iter()) {
                    *w |= u;
                }
            } else {
                kernels::over_limit_bits([x, y, z], r0, tol2, round);
            }
            return;
        }
        self.flags.resize(self.a.len(), 0);
        let (f0, f1) = self.flags.split_at_mut(split_slot);
        if parallel {
            par::join(
                || kernels::over_limit([x, y, z], r0, tol2, f0, 0),
                || kernels::over_limit([x, y, z], r1, tol2, f1, split_slot),
            );
        } else {
            kernels::over_limit([x, y, z], r0, tol2, f0, 0);
        }
        kernels::pack(&self.flags, &mut self.this_round);
    }

    /// Gauss–Seidel rounds until none fixes anything (true) or the cap is reached (false).
    ///
    /// Each region (the two halves, then the band between them) sweeps its own queue to
    /// convergence, starting forward through the slots `first_check` found over the bound. A fix
    /// queues the springs at the points it moved: those of its own region still ahead in this
    /// round's order join this round (so a first round does exactly what a full sweep would, and
    /// a correction runs down a whole chain in one round), those behind wait for the next round,
    /// which runs the other way, and those of another region wait for that region's turn. The
    /// halves move disjoint points and queue into disjoint words, so they run at once on two
    /// threads and in turn on one, with the same result; then the band, whose fixes may queue
    /// springs of the halves again. The queues are bitsets over the slots, scanned in order, so a
    /// round costs a pass over its region's words plus what it fixes; and when every queue is
    /// empty, every spring was checked after its ends last moved. Each point lists the words of
    /// its springs with their bits, in order, and each slot where its own word and its region
    /// sit in its ends' lists (`Cuts`): which side of k, or which region, a word's springs lie
    /// on depends only on the slot, so a fix ORs whole words (about ten per end) into the right
    /// queues instead of placing a dozen springs per end one by one. Orders that are not split
    /// (every grid under [`SPLIT_MIN_POINTS`]) keep a list per slot instead, both ends merged
    /// (`build_merged`): ~230 bytes a slot, which split grids up to 256² could not afford.
    fn sweeps(&mut self, pos: &mut [DVec3], report: &mut ProvotReport) -> bool {
        let words = self.this_round.len();
        self.next_round.clear();
        self.next_round.resize(words, 0);
        let [left, right, band] = self.regions.clone();
        for pend in [&mut self.band_from_left, &mut self.band_from_right] {
            pend.clear();
            pend.resize(band.len(), 0);
        }
        let slots = Slots {
            checks: &self.checks,
            aims: &self.aims,
            over_relax: self.params.over_relax,
            offsets: &self.point_words_offsets,
            words: &self.point_words,
            merged: (!self.slot_own.is_empty()).then_some(Merged {
                offsets: &self.slot_words_offsets,
                words: &self.slot_words,
                own: &self.slot_own,
            }),
        };
        let parallel = !right.is_empty() && rayon::current_num_threads() > 1;
        assert!(
            self.ends_below <= pos.len(),
            "the slots name points past the cloth"
        );
        // SAFETY: the rounds below that run at once (the two halves) move disjoint points: a
        // half's springs have both ends on its side of the split, and it fixes nothing else;
        // they index points only through the slots' ends, all below `ends_below` (asserted)
        let points = unsafe { Points::new(pos) };
        let (mut fixes, mut checks, mut sweeps) = (0u64, 0u64, 0u32);
        let max = self.params.max_sweeps;
        let converged = loop {
            let budget = max.saturating_sub(sweeps);
            let (this_lr, this_band) = self.this_round.split_at_mut(band.start);
            let (next_lr, next_band) = self.next_round.split_at_mut(band.start);
            // the halves
            let (this_l, this_r) = this_lr.split_at_mut(right.start);
            let (next_l, next_r) = next_lr.split_at_mut(right.start);
            let mut l = Sweep::new(
                &slots,
                left.start,
                this_l,
                next_l,
                band.start,
                &mut self.band_from_left,
            );
            let mut r = Sweep::new(
                &slots,
                right.start,
                this_r,
                next_r,
                band.start,
                &mut self.band_from_right,
            );
            let (dl, dr) = if parallel {
                par::join(|| l.converge(points, budget), || r.converge(points, budget))
            } else {
                (l.converge(points, budget), r.converge(points, budget))
            };
            (fixes, checks) = (fixes + l.fixes + r.fixes, checks + l.checks + r.checks);
            sweeps += dl.0.max(dr.0);
            if !(dl.1 && dr.1) {
                break false;
            }
            // the band, with what the halves queued for it
            for w in 0..band.len() {
                this_band[w] |= self.band_from_left[w] | self.band_from_right[w];
                (self.band_from_left[w], self.band_from_right[w]) = (0, 0);
            }
            let mut scratch = [];
            let out: &mut [u64] = if band.is_empty() {
                &mut scratch
            } else {
                this_lr
            };
            let mut b = Sweep::new(&slots, band.start, this_band, next_band, 0, out);
            let db = b.converge(points, max.saturating_sub(sweeps));
            (fixes, checks) = (fixes + b.fixes, checks + b.checks);
            sweeps += db.0;
            if !db.1 {
                break false;
            }
            if self.this_round[..band.start].iter().all(|&w| w == 0) {
                break true;
            }
        };
        report.sweeps = sweeps.max(1);
        // a slot `first_check` flagged is counted twice (its first check and the round's)
        report.spring_checks += checks;
        self.fixes = fixes;
        converged
    }

    /// Largest strain over the limit among the constrained springs (0 when none).
    fn excess(&self, pos: &[DVec3]) -> f64 {
        let lim = 1.0 + self.limit;
        (0..self.a.len())
            .filter(|&k| self.spring[k] != u32::MAX)
            .map(|k| {
                let l = pos[self.a[k] as usize].distance(pos[self.b[k] as usize]);
                (l / self.rest[k] - lim).max(0.0)
            })
            .fold(0.0, f64::max)
    }

    /// Moves `cloth.pos` to prev + t (pos − prev) with the largest t that meets the bound, or
    /// leaves it when the start-of-step positions `prev` break the bound themselves. Returns t.
    fn fallback(&mut self, cloth: &mut Cloth) -> Option<f64> {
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

/// The points the rounds move, shared by the two halves' sweeps on two threads.
#[derive(Clone, Copy)]
struct Points {
    ptr: *mut DVec3,
    len: usize,
}

// SAFETY: `Points::new`'s contract: sweeps running at once touch disjoint points
unsafe impl Send for Points {}
unsafe impl Sync for Points {}

impl Points {
    /// # Safety
    /// Until the last copy is dropped, `pos` is used only through them, copies used on
    /// different threads at once read and write disjoint points, and every index passed to
    /// [`Points::get`] and [`Points::add`] is below `pos.len()` (they check it only in debug
    /// builds: they run twice per spring check, the pass's innermost loop).
    unsafe fn new(pos: &mut [DVec3]) -> Points {
        Points {
            ptr: pos.as_mut_ptr(),
            len: pos.len(),
        }
    }

    #[inline(always)]
    fn get(self, p: usize) -> DVec3 {
        debug_assert!(p < self.len);
        // SAFETY: in bounds and touched by no other thread (`Points::new`'s contract)
        unsafe { *self.ptr.add(p) }
    }

    #[inline(always)]
    fn add(self, p: usize, d: DVec3) {
        debug_assert!(p < self.len);
        // SAFETY: as in `get`
        unsafe { *self.ptr.add(p) += d }
    }
}

/// The sweep order's slot arrays, borrowed apart from the queues so the rounds keep them in
/// registers instead of reloading them through `self` after every fix.
struct Slots<'a> {
    checks: &'a [SlotCheck],
    aims: &'a [SlotAim],
    over_relax: f64,
    offsets: &'a [u32],
    words: &'a [WordBits],
    merged: Option<Merged<'a>>,
}

/// `Provot::slot_words` and the rest, borrowed.
#[derive(Clone, Copy)]
struct Merged<'a> {
    offsets: &'a [u32],
    words: &'a [WordBits],
    own: &'a [u16],
}

/// The rounds of one region of the sweep order: its queues (`this` and `next`, its words from
/// `base` on) and where it queues springs of other regions (`out`, words from `out_base` on).
///
/// Two cache lines apart: the two halves' sweeps sit side by side on the caller's stack and
/// each fix writes its counters, so unaligned they share a line that bounces between the two
/// threads at every fix (pinned2 64², two threads, the pass's µs per step in three paired
/// rounds: 432/252/226 → 290/222/184).
#[repr(align(128))]
struct Sweep<'a, 's> {
    slots: &'a Slots<'s>,
    base: usize,
    this: &'a mut [u64],
    next: &'a mut [u64],
    out_base: usize,
    out: &'a mut [u64],
    fixes: u64,
    checks: u64,
}

impl<'a, 's> Sweep<'a, 's> {
    fn new(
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
    fn converge(&mut self, pos: Points, budget: u32) -> (u32, bool) {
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
    fn round<const FORWARD: bool>(&mut self, pos: Points) -> bool {
        let words = self.this.len();
        let (mut queued, mut checks) = (0u64, 0u64);
        // a few words at a time, skipping empty groups with one test: most of a round's words
        // are empty (a 50² round's queue holds tens of its 227), and the word-by-word scan cost
        // a third as much as the checks
        let mut step = 0;
        while step < words {
            let n = SCAN_GROUP.min(words - step);
            let g = if FORWARD { step } else { words - step - n };
            let any = match <&[u64; SCAN_GROUP]>::try_from(&self.this[g..g + n]) {
                Ok(group) => group.iter().fold(0, |any, &w| any | w),
                Err(_) => 1,
            };
            if any != 0 {
                for i in 0..n {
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
        pos: Points,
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
        pos: Points,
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
            // SAFETY: one region, so the list holds only its words, k's own at `own`
            return unsafe { self.queue_region::<FORWARD>(k, list, m.own[k] as usize) };
        }
        let mut queued = 0;
        for (p, w, cuts) in [(a, aim.wa, aim.cuts[0]), (b, -aim.wb, aim.cuts[1])] {
            let w = w as f64;
            if w == 0.0 {
                continue;
            }
            pos.add(p, c * w);
            let list = &sl.words[sl.offsets[p] as usize..sl.offsets[p + 1] as usize];
            let (first, own, end) = (
                cuts.own_first as usize,
                cuts.own as usize,
                cuts.own_end as usize,
            );
            // SAFETY: entries `first..end` of p's list are the words of k's region (`Cuts`),
            // k's own word at `own`
            queued |= unsafe { self.queue_region::<FORWARD>(k, &list[first..end], own - first) };
            for e in list[..first].iter().chain(&list[end..]) {
                self.out[e.word as usize - self.out_base] |= e.bits;
            }
        }
        queued
    }

    /// Queues the springs of `list` (words of k's region, ascending, k's own word at `own`)
    /// for a fix of slot `k`: those ahead of k in this round's order into this round, those
    /// behind into the next; nonzero when something went to the next.
    ///
    /// # Safety
    /// Every word of `list` is in this sweep's region (which `this` and `next` cover from
    /// `base` on), and `list[own]` is k's word.
    #[inline(always)]
    unsafe fn queue_region<const FORWARD: bool>(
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
        debug_assert!(own_word < self.this.len() && list[own].word as usize == k / 64);
        // SAFETY (the four `queue_into`s): the caller's promise
        for e in ahead {
            unsafe { queue_into(self.this, e.word as usize - base, e.bits) };
        }
        for e in behind {
            unsafe { queue_into(self.next, e.word as usize - base, e.bits) };
        }
        let mine = list[own].bits;
        unsafe { queue_into(self.this, own_word, mine & own_ahead) };
        unsafe { queue_into(self.next, own_word, mine & own_behind) };
        // every entry of a list has a bit (a point lists only words holding its springs)
        behind.len() as u64 | (mine & own_behind)
    }
}

/// `queue[w] |= bits`, unchecked in release builds: a fix queues some twenty words, and their
/// bounds checks were 2 % of pinned2's instructions.
///
/// # Safety
/// `w < queue.len()`.
#[inline(always)]
unsafe fn queue_into(queue: &mut [u64], w: usize, bits: u64) {
    debug_assert!(w < queue.len());
    // SAFETY: the caller's promise
    unsafe { *queue.get_unchecked_mut(w) |= bits }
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

/// Largest strain over the limit of any spring the pass can fix (the check tests and `check` use).
pub fn max_excess_strain(cloth: &Cloth, limit: f64) -> f64 {
    let s = &cloth.springs;
    (0..s.len())
        .filter(|&k| {
            s.alive()[k] && !(cloth.pinned[s.a()[k] as usize] && cloth.pinned[s.b()[k] as usize])
        })
        .map(|k| {
            let l = cloth.pos[s.a()[k] as usize].distance(cloth.pos[s.b()[k] as usize]);
            (l / s.rest()[k] - (1.0 + limit)).max(0.0)
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests;
