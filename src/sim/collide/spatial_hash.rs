//! A spatial hash that finds exactly the point pairs closer than a radius, in O(n).
//!
//! Points are counting-sorted by the hash bucket of their cell into arrays reused from step to
//! step (no map, no allocation once warm). With cells at least as wide as the radius, any point
//! within the radius lies in the cells covering its bounding box (8 when cells are twice the
//! radius, at most 27 around its own cell when at least the radius), so visiting those buckets
//! (each once, even when two cells share a bucket) and testing exact distances finds the same pairs
//! as a brute-force O(n²) search; the course checked only the point's own cell and missed pairs
//! that straddle a cell boundary.

use glam::DVec3;

/// Reusable sorted cell lists.
#[derive(Clone, Debug, Default)]
pub struct SpatialHash {
    cell: f64,
    mask: u64,
    /// bucket b holds `sorted[starts[b]..starts[b + 1]]`
    starts: Vec<u32>,
    sorted: Vec<u32>,
    /// `pos[sorted[k]]`: a query scans a bucket's candidates contiguously, without indirection
    sorted_pos: Vec<DVec3>,
    bucket_of: Vec<u32>,
}

/// `x.floor() as i64` without a libm call (baseline x86-64 has no rounding instruction): the same
/// value for every input, NaN and the saturated ends included.
#[inline(always)]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The write-up's cell key (PHYSICS.md), finished with a 64-bit mix so the low bits used as the
/// bucket are well spread.
#[inline]
fn cell_key(c: [i64; 3]) -> u64 {
    let h = (c[0].wrapping_mul(92_837_111)
        ^ c[1].wrapping_mul(689_287_499)
        ^ c[2].wrapping_mul(283_923_481)) as u64;
    let mut z = h ^ (h >> 33);
    z = z.wrapping_mul(0xff51_afd7_ed55_8ccd);
    z ^= z >> 33;
    z = z.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    z ^ (z >> 33)
}

impl SpatialHash {
    pub fn new() -> Self {
        Self::default()
    }

    #[inline]
    fn cell_of(&self, p: DVec3) -> [i64; 3] {
        let c = p / self.cell;
        // saturating, so even non-finite positions land in some cell
        [floor_i64(c.x), floor_i64(c.y), floor_i64(c.z)]
    }

    /// Sorts `pos` into cells of side `cell` (must be ≥ the radius later queried).
    pub fn build(&mut self, pos: &[DVec3], cell: f64) {
        let n = pos.len();
        let size = (2 * n).next_power_of_two().max(16);
        self.cell = cell;
        self.mask = size as u64 - 1;
        self.starts.clear();
        self.starts.resize(size + 1, 0);
        self.bucket_of.clear();
        for &p in pos {
            let b = (cell_key(self.cell_of(p)) & self.mask) as u32;
            self.bucket_of.push(b);
            self.starts[b as usize + 1] += 1;
        }
        for b in 0..size {
            self.starts[b + 1] += self.starts[b];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        // fill from the back of each bucket so the bucket ends up in ascending point order
        for i in (0..n).rev() {
            let b = self.bucket_of[i] as usize + 1;
            self.starts[b] -= 1;
            self.sorted[self.starts[b] as usize] = i as u32;
        }
        // `starts[b + 1]` now holds the start of bucket b; shift back to the usual layout
        self.starts.rotate_left(1);
        self.starts[size] = n as u32;
        self.sorted_pos.clear();
        self.sorted_pos
            .extend(self.sorted.iter().map(|&i| pos[i as usize]));
    }

    /// Calls `f(j, pos[i] − pos[j], squared distance)` for every j ≠ i closer than `radius` to
    /// point i, in a fixed order. `pos` must be the positions the hash was built over (the
    /// candidates' positions come from the hash's own sorted copy).
    ///
    /// The cells holding the ball's bounding box hold every neighbour: with cells at least
    /// 2·radius wide that is a 2 × 2 × 2 block (8 buckets, not 27); with cells between radius and
    /// 2·radius wide, the 27 cells around the point's own.
    #[inline]
    pub fn for_each_near(
        &self,
        pos: &[DVec3],
        i: usize,
        radius: f64,
        mut f: impl FnMut(usize, DVec3, f64),
    ) {
        let r2 = radius * radius;
        let xi = pos[i];
        let c = self.cell_of(xi);
        // the cells of x − radius and x + radius bound the ball; with cells at least 2·radius wide
        // they are at most one apart per axis (8 buckets); narrower cells need the 27 around c
        let lo = self.cell_of(xi - DVec3::splat(radius));
        let hi = self.cell_of(xi + DVec3::splat(radius));
        let span = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let (lo, span) = if span.iter().all(|&s| (0..=1).contains(&s)) {
            (lo, span)
        } else {
            (
                [
                    c[0].wrapping_sub(1),
                    c[1].wrapping_sub(1),
                    c[2].wrapping_sub(1),
                ],
                [2, 2, 2],
            )
        };
        let mut seen = [u32::MAX; 27];
        let mut n_seen = 0;
        for dx in 0..=span[0] {
            for dy in 0..=span[1] {
                for dz in 0..=span[2] {
                    let cell = [
                        lo[0].wrapping_add(dx),
                        lo[1].wrapping_add(dy),
                        lo[2].wrapping_add(dz),
                    ];
                    let b = (cell_key(cell) & self.mask) as u32;
                    if seen[..n_seen].contains(&b) {
                        continue;
                    }
                    seen[n_seen] = b;
                    n_seen += 1;
                    let (lo, hi) = (
                        self.starts[b as usize] as usize,
                        self.starts[b as usize + 1] as usize,
                    );
                    let near = self.sorted[lo..hi].iter().zip(&self.sorted_pos[lo..hi]);
                    for (&j, &xj) in near {
                        let j = j as usize;
                        if j == i {
                            continue;
                        }
                        let d = xi - xj;
                        let d2 = d.length_squared();
                        if d2 < r2 {
                            f(j, d, d2);
                        }
                    }
                }
            }
        }
    }

    /// Every unordered pair closer than `radius`, as (lower, higher) index, sorted; for tests and
    /// diagnostics (allocates).
    pub fn pairs(&self, pos: &[DVec3], radius: f64) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for i in 0..pos.len() {
            self.for_each_near(pos, i, radius, |j, _, _| {
                if i < j {
                    out.push((i as u32, j as u32));
                }
            });
        }
        out.sort_unstable();
        out
    }
}

/// The brute-force O(n²) pair set the hash must reproduce.
pub fn brute_force_pairs(pos: &[DVec3], radius: f64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            if pos[i].distance_squared(pos[j]) < radius * radius {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_without_libm_equals_floor_as_i64_everywhere() {
        let cases = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            2.999_999_999,
            -2.000_000_001,
            4.5e15,
            -4.5e15 - 0.5,
            9.3e18,
            -9.3e18,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            f64::MIN,
        ];
        for x in cases {
            assert_eq!(floor_i64(x), x.floor() as i64, "x = {x:e}");
        }
    }
}
