//! The wind's share per vertex of each triangle of a row of cells, from x/y/z copies of the row's
//! two rows of points, so the compiler runs several triangles' square roots and divisions at
//! once.

use super::{upto, widest_simd};

/// A row of `m` cells: the x/y/z copies of its lower and upper rows of points (`m + 1` each).
pub struct CellRow<'a> {
    pub below: [&'a [f64]; 3],
    pub above: [&'a [f64]; 3],
}

widest_simd! {
    /// Cell i's two triangles' shares, (unit(n)·w)·n / 3 with n = (p1 − p0) × (p2 − p0), into
    /// `out[6i .. 6i + 3]` (the even triangle (i,j),(i+1,j),(i,j+1)) and `out[6i + 3 .. 6i + 6]`
    /// (the odd one (i+1,j),(i+1,j+1),(i,j+1)); zero where `alive` (one flag per triangle) is
    /// false or n is zero. The operations and their order are `DVec3`'s (`cross`, `length`,
    /// `/`, `dot`), so the shares have the bits the scalar formula gives.
    pub fn wind_row(row: CellRow, alive: &[bool], wind: [f64; 3], out: &mut [f64]) {
        let m = out.len() / 6;
        let alive = &alive[..2 * m];
        let [bx, by, bz] = row.below;
        let [ax, ay, az] = row.above;
        let (bx, by, bz) = (&bx[..m + 1], &by[..m + 1], &bz[..m + 1]);
        let (ax, ay, az) = (&ax[..m + 1], &ay[..m + 1], &az[..m + 1]);
        let out = &mut out[..6 * m];
        for i in upto(m) {
            let p00 = [bx[i], by[i], bz[i]];
            let p10 = [bx[i + 1], by[i + 1], bz[i + 1]];
            let p01 = [ax[i], ay[i], az[i]];
            let p11 = [ax[i + 1], ay[i + 1], az[i + 1]];
            let even = share(alive[2 * i], p00, p10, p01, wind);
            let odd = share(alive[2 * i + 1], p10, p11, p01, wind);
            out[6 * i] = even[0];
            out[6 * i + 1] = even[1];
            out[6 * i + 2] = even[2];
            out[6 * i + 3] = odd[0];
            out[6 * i + 4] = odd[1];
            out[6 * i + 5] = odd[2];
        }
    }
}

/// One triangle's share, computed whatever `alive` and n are and then selected, so the loop has
/// no branch to keep it from running triangles side by side (a 0 / 0 computed for a zero n is
/// thrown away).
#[inline(always)]
fn share(alive: bool, p0: [f64; 3], p1: [f64; 3], p2: [f64; 3], w: [f64; 3]) -> [f64; 3] {
    let (u, v) = (sub(p1, p0), sub(p2, p0));
    // DVec3::cross
    let n = [
        u[1] * v[2] - v[1] * u[2],
        u[2] * v[0] - v[2] * u[0],
        u[0] * v[1] - v[0] * u[1],
    ];
    // DVec3::length: √ of the dot product, summed x, y, z
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let unit = [n[0] / len, n[1] / len, n[2] / len];
    let s = (unit[0] * w[0] + unit[1] * w[1] + unit[2] * w[2]) / 3.0;
    let keep = alive & (len != 0.0);
    let pick = |c: f64| if keep { c } else { 0.0 };
    [pick(n[0] * s), pick(n[1] * s), pick(n[2] * s)]
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
