//! Wind (PHYSICS.md): the time-varying wind vector, its force on each grid triangle, and the
//! buffers that keep those shares (and which triangles are still whole) from step to step.

use glam::DVec3;

use crate::sim::grid::triangle_count;
use crate::sim::kernels::vector::{coords_mut, split_xyz};
use crate::sim::kernels::wind_rows::{wind_row, CellRow};
use crate::sim::{par, Cloth};

/// The wind vector at time `t` (PHYSICS.md): unit(sin 1.3t, cos 0.7t, sin 0.9t) · strength.
pub fn wind_at(t: f64, strength: f64) -> DVec3 {
    DVec3::new((1.3 * t).sin(), (0.7 * t).cos(), (0.9 * t).sin()).normalize_or_zero() * strength
}

/// Rows of cells per rayon task: a few thousand triangles at the labs' widths.
const TASK_ROWS: usize = 16;

/// Wind force per grid triangle, already divided among its three vertices: (unit(n)·w)·n / 3 with
/// n = (p1 − p0) × (p2 − p0); zero for triangles gone by tearing. Triangles are in
/// [`triangle_points`](crate::sim::grid::triangle_points)'s order; `xyz` holds the points'
/// x/y/z copies the row kernel reads.
pub fn wind_triangle_forces(
    (nx, ny): (usize, usize),
    xyz: [&[f64]; 3],
    alive: &[bool],
    wind: DVec3,
    out: &mut [DVec3],
) {
    assert_eq!(out.len(), triangle_count(nx, ny), "one share per triangle");
    assert_eq!(alive.len(), out.len(), "one flag per triangle");
    let [x, y, z] = xyz;
    let w = wind.to_array();
    let row = 2 * (nx - 1);
    // each triangle's share comes from its own points alone, whoever runs its row: the same bits
    // on any number of threads
    let rows = |j0: usize, out: &mut [f64]| {
        for (dj, shares) in out.chunks_exact_mut(3 * row).enumerate() {
            let j = j0 + dj;
            let (below, above) = (j * nx..(j + 1) * nx, (j + 1) * nx..(j + 2) * nx);
            let cells = CellRow {
                below: [&x[below.clone()], &y[below.clone()], &z[below]],
                above: [&x[above.clone()], &y[above.clone()], &z[above]],
            };
            wind_row(cells, &alive[j * row..(j + 1) * row], w, shares);
        }
    };
    let out = coords_mut(out);
    if par::worth_it(out.len() / 3) {
        use rayon::prelude::*;
        out.par_chunks_mut(TASK_ROWS * 3 * row)
            .enumerate()
            .for_each(|(c, chunk)| rows(c * TASK_ROWS, chunk));
    } else {
        rows(0, out);
    }
}

/// The wind's buffers kept from step to step: which triangles are whole (recomputed only when a
/// spring broke, told by the springs' revision) and each triangle's share.
#[derive(Default)]
pub struct WindShares {
    alive: Vec<bool>,
    /// `(alive_revision, nx, ny)` that `alive` was marked for
    alive_for: Option<(u64, usize, usize)>,
    /// the points' x/y/z copies
    xyz: [Vec<f64>; 3],
    shares: Vec<DVec3>,
}

impl WindShares {
    /// Each triangle's share of the wind of `strength` at time `t`, or `None` when the cloth has
    /// no triangles (a single row or column of points).
    pub fn at(&mut self, cloth: &Cloth, t: f64, strength: f64) -> Option<&[DVec3]> {
        if cloth.nx < 2 || cloth.ny < 2 {
            return None;
        }
        let key = (cloth.springs.alive_revision(), cloth.nx, cloth.ny);
        if self.alive_for != Some(key) {
            cloth.mark_alive_triangles(&mut self.alive);
            self.alive_for = Some(key);
        }
        let n = cloth.point_count();
        let [x, y, z] = &mut self.xyz;
        for c in [&mut *x, &mut *y, &mut *z] {
            c.resize(n, 0.0);
        }
        split_xyz(&cloth.pos, x, y, z);
        self.shares
            .resize(triangle_count(cloth.nx, cloth.ny), DVec3::ZERO);
        let (xyz, grid) = ([&x[..], &y[..], &z[..]], (cloth.nx, cloth.ny));
        wind_triangle_forces(
            grid,
            xyz,
            &self.alive,
            wind_at(t, strength),
            &mut self.shares,
        );
        Some(&self.shares)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::{Lab, Orientation};
    use crate::sim::build::build_cloth;
    use crate::sim::grid::triangle_points;

    /// The course's formula on `DVec3`s, triangle by triangle in index order.
    fn by_index(cloth: &Cloth, alive: &[bool], wind: DVec3) -> Vec<DVec3> {
        (0..alive.len())
            .map(|t| {
                let [p0, p1, p2] = triangle_points(cloth.nx, t).map(|p| cloth.pos[p]);
                let n = (p1 - p0).cross(p2 - p0);
                let len = n.length();
                if !alive[t] || len == 0.0 {
                    return DVec3::ZERO;
                }
                n * ((n / len).dot(wind) / 3.0)
            })
            .collect()
    }

    fn crumpled(nx: usize, ny: usize) -> Cloth {
        let mut lab = Lab::default();
        (lab.cloth.nx, lab.cloth.ny) = (nx, ny);
        lab.cloth.orientation = Orientation::Vertical;
        let mut cloth = build_cloth(&lab);
        let mut rng = crate::sim::build::SplitMix64(7);
        for p in cloth.pos.iter_mut() {
            *p += DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            ) * 0.01;
        }
        cloth
    }

    #[test]
    fn row_kernel_gives_each_triangle_the_bits_of_the_dvec3_formula_on_one_and_two_threads() {
        // 90 × 70: above par's threshold, so two threads split the rows
        let mut cloth = crumpled(90, 70);
        for k in (0..cloth.springs.len()).step_by(13) {
            cloth.springs.kill(k);
        }
        let mut alive = Vec::new();
        cloth.mark_alive_triangles(&mut alive);
        assert!(alive.iter().any(|a| !a) && alive.iter().any(|a| *a));
        // a degenerate triangle: (0,0) moved onto (1,0)
        cloth.pos[0] = cloth.pos[1];
        let wind = wind_at(0.4, 300.0);
        let expected = by_index(&cloth, &alive, wind);
        assert_eq!(expected[0], DVec3::ZERO);
        assert!(alive[0]);
        for threads in [1, 2] {
            let out = par::with_threads(threads, || {
                WindShares::default()
                    .at(&cloth, 0.4, 300.0)
                    .unwrap()
                    .to_vec()
            })
            .unwrap();
            assert_eq!(out.len(), alive.len());
            for t in 0..out.len() {
                assert_eq!(
                    out[t].to_array().map(f64::to_bits),
                    expected[t].to_array().map(f64::to_bits),
                    "triangle {t} on {threads} thread(s)"
                );
            }
        }
    }

    #[test]
    fn shares_follow_a_tear_made_after_they_were_first_computed() {
        let mut cloth = crumpled(12, 9);
        let mut wind = WindShares::default();
        let whole = wind.at(&cloth, 0.2, 100.0).unwrap().to_vec();
        assert!(whole.iter().all(|s| *s != DVec3::ZERO));
        // (0,0)–(1,0): the bottom edge of triangle 0 alone
        let s = &cloth.springs;
        let edge =
            (0..s.len()).find(|&k| s.a()[k].min(s.b()[k]) == 0 && s.a()[k].max(s.b()[k]) == 1);
        cloth.springs.kill(edge.unwrap());
        let torn = wind.at(&cloth, 0.2, 100.0).unwrap().to_vec();
        assert_eq!(torn[0], DVec3::ZERO);
        assert_eq!(&torn[1..], &whole[1..]);
        let line = crumpled(12, 1);
        assert!(wind.at(&line, 0.2, 100.0).is_none());
    }
}
