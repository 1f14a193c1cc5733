//! Structure-of-arrays cloth state: point positions and springs, grouped for parallel work.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::DVec3;

/// The next [`Springs::alive_revision`]: one counter for the whole process, so two springs'
/// flags that differ never carry the same revision.
fn next_revision() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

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

/// All springs as parallel arrays. `colors` splits `0..len()` into ranges whose springs share no
/// point, so each range can be processed in parallel without atomics, in a fixed order.
#[derive(Clone, Debug, Default)]
pub struct Springs {
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    pub rest: Vec<f64>,
    pub kind: Vec<SpringKind>,
    /// whether each spring is intact: read through [`alive`](Self::alive), changed only through
    /// [`extend_alive`](Self::extend_alive) and [`kill`](Self::kill), which renew
    /// `alive_revision`
    alive: Vec<bool>,
    /// a number no other value of any `Springs`' `alive` has carried (0: none pushed yet): what
    /// caches derived from `alive` (the stencil's live rest lengths, the Provot pass's springs)
    /// compare every step instead of the flags, which at 256² were 2 % of a step (a memcmp)
    alive_revision: u64,
    pub colors: Vec<std::ops::Range<usize>>,
    /// CSR offsets into `incidence`, one more than there are points (empty until built)
    pub incidence_offsets: Vec<u32>,
    /// per point, its springs in ascending order, each as `spring << 1 | side` (0 = a end, 1 = b)
    pub incidence: Vec<u32>,
    /// spring indices in grid order (by point, then family): the Provot pass sweeps along it, forward
    /// and backward, so a correction travels the whole grid in one sweep
    pub grid_order: Vec<u32>,
    /// the springs by grid family and slot, when they are exactly `build_cloth`'s grid pattern
    /// (set by `build_cloth`; the force pass then runs the stencil kernel). Whoever changes `a`,
    /// `b`, `kind` or `rest` afterwards must clear it (`alive` may change freely).
    pub stencil: Option<std::sync::Arc<crate::sim::stencil::Stencil>>,
}

impl Springs {
    pub fn len(&self) -> usize {
        self.a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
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

    /// Appends the flags of new springs (their `a`, `b`, `rest` and `kind` pushed by the
    /// caller), with one new revision for them all.
    pub fn extend_alive(&mut self, alive: impl IntoIterator<Item = bool>) {
        self.alive.extend(alive);
        self.alive_revision = next_revision();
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
    pub fn build_incidence(&mut self, points: usize) {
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

    /// The rendered triangles, two per grid cell, (i,j),(i+1,j),(i,j+1) and (i+1,j),(i+1,j+1),(i,j+1),
    /// as point indices; a triangle is dropped once a spring along one of its edges has broken.
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        crate::sim::build::alive_triangles(self)
    }
}
