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

/// [`SPLIT_MIN_POINTS`] for a limited pass (`sim.provot_sweeps` ≥ 1), whose band is N more sweeps
/// over a few columns, not rounds to convergence, so the split pays from fewer points (the exact
/// pass split there lost on one thread; docs/decisions.md).
pub const LIMITED_SPLIT_MIN_POINTS: usize = 2048;

/// From how many points a grid's Provot pass of `sweeps` sweeps (0: the exact pass) is split.
pub fn split_min_points(sweeps: u32) -> usize {
    split_of(sweeps).from
}

/// Which way a split grid is cut into halves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Cut {
    /// left and right of the middle column, the band a few columns wide (the exact pass: a
    /// hanging cloth's sag crosses a row band again and again, 0.58–0.71 × as fast on two
    /// threads at 64²–100², docs/decisions.md)
    Columns,
    /// below and above the middle row, each half whole rows, as the force pass splits its
    /// rows across threads (a limited pass: each thread sweeps the points its force pass just
    /// wrote, and the runs are whole rows)
    Rows,
}

/// How a grid's pass of `sweeps` sweeps is split: from how many points, and which way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Split {
    pub(super) from: usize,
    pub(super) cut: Cut,
}

/// The split of a pass of `sweeps` sweeps (0: the exact pass).
pub(super) fn split_of(sweeps: u32) -> Split {
    if sweeps == 0 {
        Split {
            from: SPLIT_MIN_POINTS,
            cut: Cut::Columns,
        }
    } else {
        Split {
            from: LIMITED_SPLIT_MIN_POINTS,
            cut: Cut::Rows,
        }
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

/// Which part of a split grid a region of the sweep order is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Part {
    /// before the cut: both ends at i < c (a column cut) or j < c (a row cut)
    Left,
    /// both ends at i ≥ c, or j ≥ c
    Right,
    /// one end on each side
    Band,
}

/// The sweep order of a grid: the first half, the second half, the band (each starting on a
/// 64-slot word, the slots between them empty), and within each, row by row and family by family
/// over the points whose spring lies in it. Returns the runs with their families, and the
/// regions' first slots (second half, band) and the total.
fn grid_runs(
    nx: usize,
    ny: usize,
    present: [bool; 6],
    split: Split,
) -> (Vec<(kernels::Run, u8)>, [usize; 3]) {
    let across = match split.cut {
        Cut::Columns => nx,
        Cut::Rows => ny,
    };
    let cut = nx * ny >= split.from && across >= 8;
    let c = if cut { across / 2 } else { across } as i64;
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
        for j in 0..ny as i64 {
            for (f, &(di, dj)) in FAMILY_STEPS.iter().enumerate() {
                if !present[f] || j < dj {
                    continue;
                }
                // a = (i, j), b = (i − di, j − dj) on the grid; a column cut cuts the range of
                // i, a row cut takes the row or not
                let (mut lo, mut hi) = (di.max(0), nx as i64 + di.min(0));
                match (split.cut, part) {
                    (Cut::Columns, Part::Left) => hi = hi.min(c + di.min(0)),
                    (Cut::Columns, Part::Right) => lo = lo.max(c + di.max(0)),
                    (Cut::Columns, Part::Band) => {
                        (lo, hi) = (lo.max(c + di.min(0)), hi.min(c + di.max(0)))
                    }
                    (Cut::Rows, Part::Left) if j >= c => continue,
                    (Cut::Rows, Part::Right) if j - dj < c => continue,
                    (Cut::Rows, Part::Band) if j < c || j - dj >= c => continue,
                    (Cut::Rows, _) => {}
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
    starts[2] = first;
    (runs, starts)
}

/// The grid sweep order (`grid_runs`, split as `split` says) and for each of its slots
/// the spring there (u32::MAX for none), when every spring is a grid spring with its `a` end the
/// later point and no two share a slot.
pub(super) fn grid_slots(
    cloth: &Cloth,
    split: Split,
) -> Option<(Vec<kernels::Run>, [usize; 3], Vec<u32>)> {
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
    let (runs, starts) = grid_runs(nx, ny, present, split);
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
