//! The Provot pass's sweep order on a grid, and the key its cache is rebuilt on.

use crate::sim::kernels::provot as kernels;
use crate::sim::Cloth;

/// Orders with at most this many slots get per-slot word lists (`SweepOrder`): grids up to
/// 64 × 64 (about 230 bytes a slot: 2.7 MB more peak memory on pinned2's 50², 5.6 MB at 64²).
pub const MERGED_MAX_SLOTS: usize = 24_576;

/// From this many points on, a grid is swept as two halves and the band between them, the halves
/// on two threads when there are two (below it, one region: the band's extra rounds would cost
/// more than the halves save).
pub const SPLIT_MIN_POINTS: usize = 4096;

/// [`SPLIT_MIN_POINTS`] for a limited pass (`sim.provot_sweeps` ≥ 1), whose bands are N more
/// sweeps over a few rows, not rounds to convergence, so the split pays from fewer points (the
/// exact pass split there lost on one thread; docs/decisions.md).
pub const LIMITED_SPLIT_MIN_POINTS: usize = 2048;

/// From how many points a grid's Provot pass of `sweeps` sweeps (0: the exact pass) is split.
pub fn split_min_points(sweeps: u32) -> usize {
    split_of(sweeps).from
}

/// Which way a split grid is cut.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Cut {
    /// left and right of the middle column, the band a few columns wide (the exact pass: a
    /// hanging cloth's sag crosses a row band again and again, 0.58–0.71 × as fast on two
    /// threads at 64²–100², docs/decisions.md)
    Columns,
    /// into this many stripes of whole rows (at least [`MIN_STRIPE_ROWS`] each), and a band at
    /// each cut between two (a limited pass: its runs are whole rows)
    Rows(usize),
}

/// Rows a stripe of a row cut holds at least, so that the bands (the springs across a cut,
/// which reach two rows) never share a point.
pub(super) const MIN_STRIPE_ROWS: usize = 4;

/// Stripes the single sweep cuts a grid into: more than its two threads, handed out longest
/// first, so the two even out although the fixes crowd near the pins (on pinned2 three
/// quarters of them in the top quarter, docs/decisions.md); more would put more springs in the
/// bands.
pub(super) const ONE_SWEEP_STRIPES: usize = 8;

/// How a grid's pass of `sweeps` sweeps is split: from how many points, and which way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Split {
    pub(super) from: usize,
    pub(super) cut: Cut,
}

/// The split of a pass of `sweeps` sweeps (0: the exact pass): the exact pass in halves of
/// columns; the single sweep in stripes; other limited passes in two halves of rows, the form
/// the worklist's rounds take.
pub(super) fn split_of(sweeps: u32) -> Split {
    match sweeps {
        0 => Split {
            from: SPLIT_MIN_POINTS,
            cut: Cut::Columns,
        },
        1 => Split {
            from: LIMITED_SPLIT_MIN_POINTS,
            cut: Cut::Rows(ONE_SWEEP_STRIPES),
        },
        _ => Split {
            from: LIMITED_SPLIT_MIN_POINTS,
            cut: Cut::Rows(2),
        },
    }
}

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

/// What the cached springs were built from; a change rebuilds them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct CacheKey {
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
    pub(super) fn of(cloth: &Cloth) -> CacheKey {
        let s = &cloth.springs;
        // eight pin flags at a time (this runs every step): a count and a hash of where they are
        let (mut pins, mut pin_hash) = (0, 0u64);
        let flags: &[u8] = bytemuck::cast_slice(&cloth.pinned);
        let whole = flags.chunks_exact(8);
        let mut last = [0u8; 8];
        last[..whole.remainder().len()].copy_from_slice(whole.remainder());
        // flag i in byte i (the short last chunk padded with zeros): one load, not a shift per
        // flag, and whole chunks of a length the compiler knows (not a copy call per chunk)
        let words = whole.map(|eight| u64::from_le_bytes(eight.try_into().expect("8 bytes")));
        for (w, word) in words.chain([u64::from_le_bytes(last)]).enumerate() {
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

/// A region of a grid's sweep order: which springs it holds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Region {
    /// every spring (a grid not split)
    All,
    /// both ends in columns below c
    Left(i64),
    /// both ends in columns from c on
    Right(i64),
    /// one end each side of column c
    Columns(i64),
    /// both ends in rows lo .. hi
    Stripe(i64, i64),
    /// one end each side of row c
    Rows(i64),
}

/// The regions a grid's order is split into: its stripes (regions that share no point), then
/// its bands, and how many stripes.
fn regions(nx: usize, ny: usize, split: Split) -> (Vec<Region>, usize) {
    let small = nx * ny < split.from;
    match split.cut {
        Cut::Columns if !small && nx >= 8 => {
            let c = (nx / 2) as i64;
            (
                vec![Region::Left(c), Region::Right(c), Region::Columns(c)],
                2,
            )
        }
        Cut::Rows(parts) if !small && parts.min(ny / MIN_STRIPE_ROWS) >= 2 => {
            let parts = parts.min(ny / MIN_STRIPE_ROWS);
            let cut = |m: usize| (m * ny / parts) as i64;
            let stripes = (0..parts).map(|m| Region::Stripe(cut(m), cut(m + 1)));
            let bands = (1..parts).map(|m| Region::Rows(cut(m)));
            (stripes.chain(bands).collect(), parts)
        }
        _ => (vec![Region::All], 1),
    }
}

/// A grid's sweep order: its regions (see [`regions`]), each starting on a 64-slot word (the
/// slots between them empty), and within each, row by row and family by family over the points
/// whose spring lies in it.
pub(super) struct GridOrder {
    pub(super) runs: Vec<kernels::Run>,
    /// each region's first slot, ascending from 0
    pub(super) starts: Vec<usize>,
    /// how many of the regions are stripes (the first ones)
    pub(super) stripes: usize,
    /// per slot, the spring there (u32::MAX: none)
    pub(super) slots: Vec<u32>,
}

impl GridOrder {
    /// The two halves' first slots (second half, band) for the worklist's order, which takes
    /// two halves and a band or one region.
    pub(super) fn halves(&self) -> [usize; 2] {
        match self.starts[..] {
            [_, right, band] if self.stripes == 2 => [right, band],
            _ => [self.slots.len(); 2],
        }
    }
}

/// The runs of a grid's order split as `split` says, with their families, the regions' first
/// slots and how many are stripes, and the slots in all.
fn grid_runs(
    nx: usize,
    ny: usize,
    present: [bool; 6],
    split: Split,
) -> (Vec<(kernels::Run, u8)>, Vec<usize>, usize, usize) {
    let (regions, stripes) = regions(nx, ny, split);
    let mut runs = Vec::new();
    let mut first = 0usize;
    let mut starts = Vec::with_capacity(regions.len());
    for &region in &regions {
        first = first.next_multiple_of(64);
        starts.push(first);
        for j in 0..ny as i64 {
            for (f, &(di, dj)) in FAMILY_STEPS.iter().enumerate() {
                if !present[f] || j < dj {
                    continue;
                }
                // a = (i, j), b = (i − di, j − dj) on the grid; a column region cuts the range
                // of i, a row region takes the row or not
                let (mut lo, mut hi) = (di.max(0), nx as i64 + di.min(0));
                match region {
                    Region::All => {}
                    Region::Left(c) => hi = hi.min(c + di.min(0)),
                    Region::Right(c) => lo = lo.max(c + di.max(0)),
                    Region::Columns(c) => (lo, hi) = (lo.max(c + di.min(0)), hi.min(c + di.max(0))),
                    Region::Stripe(r0, r1) if j - dj < r0 || j >= r1 => continue,
                    Region::Rows(c) if j < c || j - dj >= c => continue,
                    Region::Stripe(..) | Region::Rows(_) => {}
                }
                if hi <= lo {
                    continue;
                }
                let run = kernels::Run {
                    first: first as u32,
                    len: (hi - lo) as u32,
                    a: (j * nx as i64 + lo) as u32,
                    offset: (dj * nx as i64 + di) as u32,
                };
                runs.push((run, f as u8));
                first += (hi - lo) as usize;
            }
        }
    }
    (runs, starts, stripes, first)
}

/// The grid sweep order (`grid_runs`, split as `split` says) and for each of its slots the
/// spring there, when every spring is a grid spring with its `a` end the later point and no two
/// share a slot.
pub(super) fn grid_slots(cloth: &Cloth, split: Split) -> Option<GridOrder> {
    let (nx, ny, s) = (cloth.nx, cloth.ny, &cloth.springs);
    let n = nx * ny;
    let mut family = vec![0u8; s.len()];
    let mut present = [false; 6];
    for (k, (&a, &b)) in s.a().iter().zip(s.b()).enumerate() {
        let (a, b) = (a as usize, b as usize);
        let (da, db) = ((a % nx, a / nx), (b % nx, b / nx));
        let d = (da.0 as i64 - db.0 as i64, da.1 as i64 - db.1 as i64);
        let f = FAMILY_STEPS.iter().position(|&f| f == d)?;
        family[k] = f as u8;
        present[f] = true;
    }
    let (runs, starts, stripes, total) = grid_runs(nx, ny, present, split);
    // the slot of (family, a end)
    let mut slot_of = vec![u32::MAX; 6 * n];
    for &(run, f) in &runs {
        for i in 0..run.len {
            slot_of[f as usize * n + (run.a + i) as usize] = run.first + i;
        }
    }
    let mut slots = vec![u32::MAX; total];
    for k in 0..s.len() {
        let slot = slot_of[family[k] as usize * n + s.a()[k] as usize];
        if slot == u32::MAX || slots[slot as usize] != u32::MAX {
            return None;
        }
        slots[slot as usize] = k as u32;
    }
    Some(GridOrder {
        runs: runs.into_iter().map(|(r, _)| r).collect(),
        starts,
        stripes,
        slots,
    })
}
