//! Building the grid and its springs from a `Lab`.

use glam::DVec3;

use crate::lab::{Lab, Orientation};
use crate::sim::{Cloth, SpringKind, Springs};

/// Builds the cloth described by `lab.cloth` (PHYSICS.md, "The cloth" and "Springs").
pub fn build_cloth(lab: &Lab) -> Cloth {
    let c = &lab.cloth;
    let (nx, ny) = (c.nx, c.ny);
    let offset = DVec3::from_array(c.offset);
    let mut rng = SplitMix64(lab.sim.seed);
    let mut pos = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let x = c.width * i as f64 / (nx - 1).max(1) as f64;
            let y = c.height * j as f64 / (ny - 1).max(1) as f64;
            let p = match c.orientation {
                Orientation::Horizontal => DVec3::new(x, 1.0, y),
                Orientation::Vertical => DVec3::new(x, y, rng.uniform(-0.001, 0.001)),
            };
            pos.push(p + offset);
        }
    }
    let mut pinned = vec![false; nx * ny];
    for &[i, j] in &c.pinned {
        pinned[j * nx + i] = true;
    }

    let mut springs = Springs::default();
    let mut add = |a: usize, b: usize, kind: SpringKind| {
        springs.a.push(a as u32);
        springs.b.push(b as u32);
        springs.rest.push(pos[a].distance(pos[b]));
        springs.kind.push(kind);
        springs.alive.push(true);
    };
    for j in 0..ny {
        for i in 0..nx {
            let p = j * nx + i;
            if c.structural {
                if i >= 1 {
                    add(p, p - 1, SpringKind::Structural);
                }
                if j >= 1 {
                    add(p, p - nx, SpringKind::Structural);
                }
            }
            if c.shearing && j >= 1 {
                if i >= 1 {
                    add(p, p - nx - 1, SpringKind::Shearing);
                }
                if i + 1 < nx {
                    add(p, p - nx + 1, SpringKind::Shearing);
                }
            }
            if c.bending {
                if i >= 2 {
                    add(p, p - 2, SpringKind::Bending);
                }
                if j >= 2 {
                    add(p, p - 2 * nx, SpringKind::Bending);
                }
            }
        }
    }
    springs.colors = vec![0..springs.len()];

    Cloth {
        nx,
        ny,
        prev: pos.clone(),
        vel: vec![DVec3::ZERO; nx * ny],
        rest_pos: pos.clone(),
        pos,
        pinned,
        springs,
    }
}

pub(crate) fn alive_triangles(cloth: &Cloth) -> Vec<[u32; 3]> {
    // A triangle is gone once any spring along one of its edges has broken.
    let nx = cloth.nx;
    let mut broken = std::collections::HashSet::new();
    let s = &cloth.springs;
    for k in 0..s.len() {
        if !s.alive[k] {
            let (a, b) = (s.a[k], s.b[k]);
            broken.insert((a.min(b), a.max(b)));
        }
    }
    let edge_ok = |a: usize, b: usize| !broken.contains(&(a.min(b) as u32, a.max(b) as u32));
    let mut tris = Vec::with_capacity(2 * (cloth.nx - 1) * (cloth.ny - 1));
    for j in 0..cloth.ny.saturating_sub(1) {
        for i in 0..nx.saturating_sub(1) {
            let p00 = j * nx + i;
            let (p10, p01, p11) = (p00 + 1, p00 + nx, p00 + nx + 1);
            for t in [[p00, p10, p01], [p10, p11, p01]] {
                if edge_ok(t[0], t[1]) && edge_ok(t[1], t[2]) && edge_ok(t[2], t[0]) {
                    tris.push([t[0] as u32, t[1] as u32, t[2] as u32]);
                }
            }
        }
    }
    tris
}

/// A tiny seeded generator (SplitMix64) so jitter is reproducible from `sim.seed` on every platform.
pub(crate) struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// uniform in [lo, hi)
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}
