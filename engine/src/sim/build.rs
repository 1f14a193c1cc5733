//! Building the grid and its springs from a `Lab`: positions, pins, springs sorted into colours
//! that share no point, and the per-point incidence lists the force gather walks.

use glam::DVec3;

use crate::lab::{Lab, Orientation};
use crate::sim::cloth::SpringList;
use crate::sim::{Cloth, SpringKind, Springs};

/// Springs of one grid family share a point only with springs whose start point is one (or, for
/// bending, two) grid steps away along one axis, so a parity bit per family separates them:
/// 6 families × 2 parities = 12 colours for any grid.
const COLOURS: usize = 12;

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
    // validation keeps pins on the grid; one off it (a hand-built lab) pins nothing
    for &[i, j] in &c.pinned {
        if i < nx && j < ny {
            pinned[j * nx + i] = true;
        }
    }

    // (colour, a, b, kind) in grid order; sorted by colour below (stable, so each colour stays in
    // grid order and its memory accesses stay close together).
    let mut list: Vec<(u8, u32, u32, SpringKind, u32)> = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let p = j * nx + i;
            let mut add = |family: usize, bit: usize, b: usize, kind: SpringKind| {
                let grid_index = list.len() as u32;
                list.push((
                    (2 * family + bit) as u8,
                    p as u32,
                    b as u32,
                    kind,
                    grid_index,
                ));
            };
            if c.structural {
                if i >= 1 {
                    add(0, i % 2, p - 1, SpringKind::Structural);
                }
                if j >= 1 {
                    add(1, j % 2, p - nx, SpringKind::Structural);
                }
            }
            if c.shearing && j >= 1 {
                if i >= 1 {
                    add(2, i % 2, p - nx - 1, SpringKind::Shearing);
                }
                if i + 1 < nx {
                    add(3, i % 2, p - nx + 1, SpringKind::Shearing);
                }
            }
            if c.bending {
                if i >= 2 {
                    add(4, (i / 2) % 2, p - 2, SpringKind::Bending);
                }
                if j >= 2 {
                    add(5, (j / 2) % 2, p - 2 * nx, SpringKind::Bending);
                }
            }
        }
    }
    list.sort_by_key(|s| s.0);

    let mut springs = SpringList::default();
    let mut start = 0;
    for colour in 0..COLOURS as u8 {
        let end = start + list[start..].iter().take_while(|s| s.0 == colour).count();
        if end > start {
            springs.colors.push(start..end);
        }
        start = end;
    }
    springs.grid_order = vec![0; list.len()];
    for (k, &(_, a, b, kind, grid_index)) in list.iter().enumerate() {
        springs.grid_order[grid_index as usize] = k as u32;
        springs.a.push(a);
        springs.b.push(b);
        springs.rest.push(pos[a as usize].distance(pos[b as usize]));
        springs.kind.push(kind);
    }
    let springs = Springs::new(nx * ny, springs, Some((nx, ny)));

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

/// A tiny seeded generator (SplitMix64) so jitter is reproducible from `sim.seed` on every platform.
pub struct SplitMix64(pub u64);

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_share_no_point_and_cover_every_spring() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (13, 9);
        let cloth = build_cloth(&lab);
        let s = &cloth.springs;
        assert!(s.colors().len() <= COLOURS);
        let mut covered = 0;
        for range in s.colors() {
            let mut seen = vec![false; cloth.point_count()];
            for k in range.clone() {
                for p in [s.a()[k], s.b()[k]] {
                    assert!(
                        !seen[p as usize],
                        "colour {range:?} touches point {p} twice"
                    );
                    seen[p as usize] = true;
                }
            }
            covered += range.len();
        }
        assert_eq!(covered, s.len());
    }

    #[test]
    fn incidence_lists_every_spring_at_both_ends() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (7, 5);
        let cloth = build_cloth(&lab);
        let s = &cloth.springs;
        let mut ends = 0;
        for p in 0..cloth.point_count() {
            for &e in s.incident(p) {
                let (k, side) = ((e >> 1) as usize, e & 1);
                let end = if side == 0 { s.a()[k] } else { s.b()[k] };
                assert_eq!(end as usize, p);
                ends += 1;
            }
        }
        assert_eq!(ends, 2 * s.len());
    }

    #[test]
    fn a_broken_structural_spring_removes_the_two_triangles_along_it() {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (4, 4);
        let mut cloth = build_cloth(&lab);
        assert_eq!(cloth.triangles().len(), 18);
        let s = &mut cloth.springs;
        // the horizontal structural spring between (1,1) and (2,1): interior, so two triangles
        let k = (0..s.len())
            .find(|&k| (s.a()[k].min(s.b()[k]), s.a()[k].max(s.b()[k])) == (5, 6))
            .unwrap();
        s.kill(k);
        let tris = cloth.triangles();
        assert_eq!(tris.len(), 16);
        for t in &tris {
            assert!(
                !(t.contains(&5) && t.contains(&6)),
                "{t:?} still uses the torn edge"
            );
        }
    }
}
