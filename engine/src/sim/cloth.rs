//! Structure-of-arrays cloth state: point positions and springs, grouped for parallel work.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;

pub use crate::sim::grid::SpringKind;

/// The next [`Springs::alive_revision`] or [`Springs::topology`]: one counter for the whole
/// process, so two springs' flags or topologies that differ never carry the same number.
fn next_revision() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// All springs as parallel arrays. `colors` splits `0..len()` into ranges whose springs share no
/// point, so each range can be processed in parallel without atomics, in a fixed order.
///
/// Built once ([`Springs::new`]) and never changed but for breaking springs ([`kill`]), so what
/// is derived from the topology cannot go stale: the incidence lists are built here, and the
/// force kernel's stencil layout is a cache keyed on [`topology`](Self::topology); caches of
/// the intact flags key on [`alive_revision`](Self::alive_revision).
///
/// [`kill`]: Self::kill
#[derive(Clone, Debug, Default)]
pub struct Springs {
    a: Vec<u32>,
    b: Vec<u32>,
    rest: Vec<f64>,
    kind: Vec<SpringKind>,
    /// whether each spring is intact, changed only through [`kill`](Self::kill), which renews
    /// `alive_revision`
    alive: Vec<bool>,
    /// a number no other value of any `Springs`' `alive` has carried (0: none built yet): what
    /// caches derived from `alive` (the stencil's live rest lengths, the Provot pass's springs)
    /// compare every step instead of the flags
    alive_revision: u64,
    colors: Vec<std::ops::Range<usize>>,
    /// CSR offsets into `incidence`, one more than there are points
    incidence_offsets: Vec<u32>,
    /// per point, its springs in ascending order, each as `spring << 1 | side` (0 = a end, 1 = b)
    incidence: Vec<u32>,
    /// spring indices in grid order (by point, then family): the Provot pass sweeps along it,
    /// forward and backward, so a correction travels the whole grid in one sweep (empty: index
    /// order)
    grid_order: Vec<u32>,
    /// the nx × ny grid the springs were built on (None: no grid, or the grid forgotten), for the
    /// stencil kernel's layout where the springs are `build_cloth`'s grid pattern
    grid: Option<(usize, usize)>,
    /// a number no other spring set of any `Springs` has carried (clones share it): what caches
    /// derived from a, b, rest, kind and grid compare
    topology: u64,
}

/// What [`Springs::new`] builds from: one entry per spring in each list, in spring order.
#[derive(Clone, Debug, Default)]
pub struct SpringList {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub rest: Vec<f64>,
    pub kind: Vec<SpringKind>,
    /// consecutive ranges covering every spring, whose springs share no point
    pub colors: Vec<std::ops::Range<usize>>,
    /// a permutation of the springs in grid order, or empty
    pub grid_order: Vec<u32>,
}

impl Springs {
    /// The springs of `list`, all intact, between `points` points, built on the nx × ny `grid`
    /// if any (where they are exactly `build_cloth`'s pattern, the force pass runs the stencil
    /// kernel).
    ///
    /// # Panics
    /// When the lists differ in length, an end is not below `points`, the colours do not cover
    /// the springs in consecutive ranges, or `grid_order` is neither empty nor a permutation.
    pub fn new(points: usize, list: SpringList, grid: Option<(usize, usize)>) -> Springs {
        let SpringList {
            a,
            b,
            rest,
            kind,
            colors,
            grid_order,
        } = list;
        let n = a.len();
        assert!(
            b.len() == n && rest.len() == n && kind.len() == n,
            "spring lists of different lengths"
        );
        assert!(
            a.iter().chain(&b).all(|&p| (p as usize) < points),
            "a spring end beyond the {points} points"
        );
        let mut next = 0;
        for r in &colors {
            assert!(
                r.start == next && r.end >= r.start,
                "colours {colors:?} of {n} springs"
            );
            next = r.end;
        }
        assert!(next == n, "colours {colors:?} of {n} springs");
        if !grid_order.is_empty() {
            let mut seen = vec![false; n];
            for &k in &grid_order {
                assert!(
                    (k as usize) < n && !std::mem::replace(&mut seen[k as usize], true),
                    "grid order is not a permutation of the springs"
                );
            }
            assert!(
                grid_order.len() == n,
                "grid order is not a permutation of the springs"
            );
        }
        let mut springs = Springs {
            a,
            b,
            rest,
            kind,
            alive: vec![true; n],
            alive_revision: next_revision(),
            colors,
            incidence_offsets: Vec::new(),
            incidence: Vec::new(),
            grid_order,
            grid,
            topology: next_revision(),
        };
        springs.build_incidence(points);
        springs
    }

    /// The lists these springs were built from (to build a changed set with [`Springs::new`]).
    pub fn to_list(&self) -> SpringList {
        SpringList {
            a: self.a.clone(),
            b: self.b.clone(),
            rest: self.rest.clone(),
            kind: self.kind.clone(),
            colors: self.colors.clone(),
            grid_order: self.grid_order.clone(),
        }
    }

    pub fn len(&self) -> usize {
        self.a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }
    /// Each spring's first end.
    pub fn a(&self) -> &[u32] {
        &self.a
    }
    /// Each spring's second end.
    pub fn b(&self) -> &[u32] {
        &self.b
    }
    /// Each spring's rest length, m.
    pub fn rest(&self) -> &[f64] {
        &self.rest
    }
    /// Each spring's family.
    pub fn kind(&self) -> &[SpringKind] {
        &self.kind
    }
    /// Consecutive ranges of springs that share no point.
    pub fn colors(&self) -> &[std::ops::Range<usize>] {
        &self.colors
    }
    /// The springs in grid order (empty: index order).
    pub fn grid_order(&self) -> &[u32] {
        &self.grid_order
    }
    /// The nx × ny grid the springs were built on, if any.
    pub fn grid(&self) -> Option<(usize, usize)> {
        self.grid
    }
    /// Equal for two spring sets exactly when a, b, rest, kind and grid are (see the field).
    pub fn topology(&self) -> u64 {
        self.topology
    }
    /// Forgets the grid, so the force pass runs the generic per-spring loop (the tests compare
    /// the two).
    pub fn drop_stencil(&mut self) {
        self.grid = None;
        self.topology = next_revision();
    }
    /// Whether each spring is intact.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    /// Changes whenever [`alive`](Self::alive) does, to a value no other state of any springs'
    /// flags has had: equal revisions mean equal flags (clones share theirs until one changes).
    pub fn alive_revision(&self) -> u64 {
        self.alive_revision
    }

    /// Breaks spring `k` for good (nothing when it is already broken).
    pub fn kill(&mut self, k: usize) {
        if self.alive[k] {
            self.alive[k] = false;
            self.alive_revision = next_revision();
        }
    }

    pub fn alive_count(&self) -> usize {
        self.alive.iter().filter(|&&a| a).count()
    }

    /// Builds the per-point incidence lists (the force gather reads them so that each point sums
    /// its spring forces itself, in a fixed order, without atomics).
    fn build_incidence(&mut self, points: usize) {
        let mut counts = vec![0u32; points + 1];
        for k in 0..self.len() {
            counts[self.a[k] as usize + 1] += 1;
            counts[self.b[k] as usize + 1] += 1;
        }
        for p in 0..points {
            counts[p + 1] += counts[p];
        }
        let mut fill = counts.clone();
        let mut incidence = vec![0u32; 2 * self.len()];
        for k in 0..self.len() {
            for (side, p) in [(0, self.a[k]), (1, self.b[k])] {
                let slot = &mut fill[p as usize];
                incidence[*slot as usize] = (k as u32) << 1 | side;
                *slot += 1;
            }
        }
        self.incidence_offsets = counts;
        self.incidence = incidence;
    }

    /// The springs at point `p`, encoded as in `incidence`.
    pub fn incident(&self, p: usize) -> &[u32] {
        let (lo, hi) = (self.incidence_offsets[p], self.incidence_offsets[p + 1]);
        &self.incidence[lo as usize..hi as usize]
    }
}

/// The cloth: an nx × ny grid, row-major with x fastest (index = j·nx + i).
#[derive(Clone, Debug)]
pub struct Cloth {
    pub nx: usize,
    pub ny: usize,
    pub pos: Vec<DVec3>,
    /// Verlet's previous positions
    pub prev: Vec<DVec3>,
    /// velocities, for velocity-based integrators
    pub vel: Vec<DVec3>,
    pub pinned: Vec<bool>,
    /// initial positions (pinned points stay here; pinned drift is measured against it)
    pub rest_pos: Vec<DVec3>,
    pub springs: Springs,
}

impl Cloth {
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }
    pub fn point_count(&self) -> usize {
        self.pos.len()
    }

    /// Marks in `alive` (one flag per grid triangle) which triangles still have all their edges.
    pub fn mark_alive_triangles(&self, alive: &mut Vec<bool>) {
        let s = &self.springs;
        crate::sim::grid::mark_alive_triangles((self.nx, self.ny), (s.a(), s.b(), s.alive()), alive)
    }

    /// The rendered triangles, two per grid cell, (i,j),(i+1,j),(i,j+1) and (i+1,j),(i+1,j+1),(i,j+1),
    /// as point indices; a triangle is dropped once a spring along one of its edges has broken.
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        let mut alive = Vec::new();
        self.mark_alive_triangles(&mut alive);
        (0..alive.len())
            .filter(|&t| alive[t])
            .map(|t| crate::sim::grid::triangle_points(self.nx, t).map(|p| p as u32))
            .collect()
    }
}
