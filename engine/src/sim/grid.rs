//! The grid's facts, defined once: the spring families and their offsets, the two triangles
//! of each cell, which triangles a spring is an edge of, and the triangles around a point that
//! share their wind with it.

use glam::DVec3;

use crate::sim::kernels::upto;

/// Which of the three spring families a spring belongs to (PHYSICS.md, "Springs").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum SpringKind {
    Structural = 0,
    Shearing = 1,
    Bending = 2,
}

impl SpringKind {
    pub const ALL: [SpringKind; 3] = [
        SpringKind::Structural,
        SpringKind::Shearing,
        SpringKind::Bending,
    ];
    pub fn name(self) -> &'static str {
        match self {
            SpringKind::Structural => "structural",
            SpringKind::Shearing => "shearing",
            SpringKind::Bending => "bending",
        }
    }
}

/// Structural along x, structural along y, shear ↘ (to i−1, j−1), shear ↙ (to i+1, j−1), bending
/// along x, bending along y: the order of `build_cloth`'s colours.
pub const FAMILIES: usize = 6;

/// Each family's spring kind.
pub const FAMILY_KIND: [SpringKind; FAMILIES] = [
    SpringKind::Structural,
    SpringKind::Structural,
    SpringKind::Shearing,
    SpringKind::Shearing,
    SpringKind::Bending,
    SpringKind::Bending,
];

/// Per family, (dx, dy): the spring with its `a` end at (i, j) has its `b` end at (i − dx, j − dy).
pub const FAMILY_STEP: [(isize, usize); FAMILIES] =
    [(1, 0), (0, 1), (1, 1), (-1, 1), (2, 0), (0, 2)];

/// Number of rendered triangles of an nx × ny grid (two per cell).
pub fn triangle_count(nx: usize, ny: usize) -> usize {
    2 * nx.saturating_sub(1) * ny.saturating_sub(1)
}

/// The three point indices of grid triangle `t` (cell = t / 2; even t is (i,j),(i+1,j),(i,j+1),
/// odd t is (i+1,j),(i+1,j+1),(i,j+1)).
pub fn triangle_points(nx: usize, t: usize) -> [usize; 3] {
    let cell = t / 2;
    let (i, j) = (cell % (nx - 1), cell / (nx - 1));
    let p00 = j * nx + i;
    let (p10, p01, p11) = (p00 + 1, p00 + nx, p00 + nx + 1);
    if t.is_multiple_of(2) {
        [p00, p10, p01]
    } else {
        [p10, p11, p01]
    }
}

/// The grid triangles having the segment a–b as an edge (at most two; none for springs that are
/// not triangle edges, such as bending springs or the (i,j)–(i−1,j−1) shear diagonal).
pub fn edge_triangles(nx: usize, ny: usize, a: usize, b: usize) -> [Option<usize>; 2] {
    let (lo, hi) = (a.min(b), a.max(b));
    let (i, j) = (lo % nx, lo / nx);
    let (hi_i, hi_j) = (hi % nx, hi / nx);
    let tri = |ci: usize, cj: usize, t: usize| -> Option<usize> {
        (ci + 1 < nx && cj + 1 < ny).then(|| 2 * (cj * (nx - 1) + ci) + t)
    };
    if hi_j == j && hi_i == i + 1 {
        // horizontal edge (i,j)-(i+1,j): bottom of cell (i,j) (even), top of cell (i,j-1) (odd)
        [tri(i, j, 0), j.checked_sub(1).and_then(|cj| tri(i, cj, 1))]
    } else if hi_j == j + 1 && hi_i == i {
        // vertical edge (i,j)-(i,j+1): left of cell (i,j) (even), right of cell (i-1,j) (odd)
        [tri(i, j, 0), i.checked_sub(1).and_then(|ci| tri(ci, j, 1))]
    } else if hi_j == j + 1 && hi_i + 1 == i {
        // anti-diagonal (i,j)-(i-1,j+1): shared by both triangles of cell (i-1,j)
        [tri(i - 1, j, 0), tri(i - 1, j, 1)]
    } else {
        [None, None]
    }
}

/// Marks in `alive` (one flag per triangle of the nx × ny grid) which triangles still have all
/// their edges, of the springs `a[k]`–`b[k]` intact where `intact[k]`.
pub fn mark_alive_triangles(
    (nx, ny): (usize, usize),
    (a, b, intact): (&[u32], &[u32], &[bool]),
    alive: &mut Vec<bool>,
) {
    alive.clear();
    alive.resize(triangle_count(nx, ny), true);
    for k in 0..intact.len() {
        if !intact[k] {
            for t in edge_triangles(nx, ny, a[k] as usize, b[k] as usize)
                .into_iter()
                .flatten()
            {
                alive[t] = false;
            }
        }
    }
}

/// The wind force on point p: the shares of its up to six triangles, in a fixed order.
#[inline]
pub fn wind_at_point(nx: usize, ny: usize, w: &[DVec3], p: usize) -> DVec3 {
    let (i, j) = (p % nx, p / nx);
    wind_at_cell_corner(nx, (j >= 1, j + 1 < ny), w, i, j)
}

/// [`wind_at_point`] for every point (i, j) of row j, in order: `add(i, force)`.
#[inline]
pub fn wind_along_row(
    nx: usize,
    ny: usize,
    w: &[DVec3],
    j: usize,
    mut add: impl FnMut(usize, DVec3),
) {
    let below_above = (j >= 1, j + 1 < ny);
    for i in upto(nx) {
        add(i, wind_at_cell_corner(nx, below_above, w, i, j));
    }
}

/// The shares of the up to six triangles around (i, j), in a fixed order; `(below, above)`:
/// whether the grid has rows j − 1 and j + 1.
#[inline(always)]
fn wind_at_cell_corner(
    nx: usize,
    (below, above): (bool, bool),
    w: &[DVec3],
    i: usize,
    j: usize,
) -> DVec3 {
    let cell = |ci: usize, cj: usize| 2 * (cj * (nx - 1) + ci);
    let (left, right) = (i >= 1, i + 1 < nx);
    let mut f = DVec3::ZERO;
    if right && above {
        f += w[cell(i, j)];
    }
    if left && above {
        f += w[cell(i - 1, j)] + w[cell(i - 1, j) + 1];
    }
    if right && below {
        f += w[cell(i, j - 1)] + w[cell(i, j - 1) + 1];
    }
    if left && below {
        f += w[cell(i - 1, j - 1) + 1];
    }
    f
}
