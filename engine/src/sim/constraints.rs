//! Provot's constraint pass (SIGGRAPH 1995): no spring longer than (1 + limit) · rest, guaranteed
//! after every step by default, or at most N Gauss–Seidel sweeps with the bound reported.
//!
//! A heavy cloth hanging from a few pins puts nearly every spring on its limit, and Gauss–Seidel
//! projections crawl there: the constraints are nearly redundant (a bending spring is implied by
//! its two structural springs) and a sagging chain needs many sweeps to be pulled back up. The
//! pass has two parts:
//!
//! 1. **Gauss–Seidel sweeps**, alternately forward and backward, run as a worklist: a first check
//!    of every spring (squared lengths, a vector loop over x/y/z copies of the positions) queues
//!    the springs over the bound, and later checks visit only the springs at points that moved,
//!    in sweep order, so they do exactly what full sweeps would at the cost of what they fix
//!    (the rounds live in [`crate::sim::kernels::sweep`]). On `build_cloth`'s grid (from
//!    [`SPLIT_MIN_POINTS`], [`LIMITED_SPLIT_MIN_POINTS`] for a limited pass) the order is the
//!    left half of the columns (the lower half of the rows for a limited pass of two sweeps or
//!    more), the other half, then the band of springs that cross between them; the halves share
//!    no point, so on two threads they run at once, on one in turn, with the same bits. Within a
//!    region the order is row by row, family by family, so the first check runs over contiguous
//!    slots. Only springs beyond the tolerance are touched, so the bound holds exactly when every
//!    queue runs dry.
//!    Corrections aim [`SLACK`] below the limit and are over-relaxed by [`OVER_RELAX`], unlike
//!    PHYSICS.md's projection to the limit exactly: a spring left on its limit is stretched over
//!    it again by the next step's gravity (docs/decisions.md has the measurements).
//! 2. **A guaranteed finish.** The feasible set F = ∩ {|pa − pb| ≤ (1 + limit + tol) · rest} is
//!    convex, and the start-of-step positions x0 (`cloth.prev`, which every integrator sets) are
//!    in it: the previous step ended in F, a cloth at rest is in F, and a tear only drops a
//!    constraint. If the sweeps stop at their cap with x1 ∉ F, the positions x0 + t (x1 − x0) are
//!    in F for t the smallest root over violated springs of |d0 + t (d1 − d0)| = L (each spring's
//!    feasible t is an interval containing 0). One exact pass, so the bound always holds; it is
//!    reported as a fallback with its t. Only when x0 itself is outside F (the limit was lowered
//!    live, or positions were edited between steps) is the bound not met: a cap hit.
//!
//! With `sim.provot_sweeps` = N ≥ 1 the pass stops after N sweeps over the whole order (halves
//! and band) without the finish: the course's single pass at N = 1, the bound then reported by
//! `max_strain`, not promised. A limited pass cuts a grid between rows instead of columns (its
//! runs are whole rows), and on a grid the single sweep is one straight pass over the order
//! ([`crate::sim::kernels::one_sweep`]): a worklist saves nothing when every spring is checked
//! once anyway. Its order is eight stripes of rows, then the bands between them; two threads
//! take the stripes longest first and each band once its stripes are swept, so they even out
//! although the fixes crowd near the pins.

use glam::DVec3;

use crate::sim::kernels::one_sweep::OneSweep;
use crate::sim::kernels::provot as kernels;
use crate::sim::kernels::sweep::{Slot, SweepOrder, SweepParams};
use crate::sim::{par, Cloth};

mod fallback;
mod one_sweep;
mod order;

pub use fallback::blend_root;
use order::{grid_slots, split_of, CacheKey};
pub use order::{split_min_points, LIMITED_SPLIT_MIN_POINTS, MERGED_MAX_SLOTS, SPLIT_MIN_POINTS};

/// After every step no spring's strain exceeds the limit by more than this (unless a cap hit is
/// reported, or the sweeps are limited). Springs within it are left alone by the sweeps.
pub const GUARANTEED_TOLERANCE: f64 = 1e-4;

/// A corrected spring ends this strain below its limit.
pub const SLACK: f64 = 1e-3;

/// Over-relaxation of each correction (successive over-relaxation of the projections).
pub const OVER_RELAX: f64 = 1.5;

/// Gauss–Seidel sweeps per step at most before the exact fallback finishes the pass (a round of
/// the two halves counts once, the band's rounds on top); far above what the labs need, as the
/// fallback takes back motion.
pub const MAX_SWEEPS: u32 = 2000;

/// The knobs of the pass, defaulting to the constants above (kept as data so they can be measured
/// against each other).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProvotParams {
    pub over_relax: f64,
    pub slack: f64,
    /// the cap of the default pass, before its exact finish
    pub max_sweeps: u32,
    /// `sim.provot_sweeps`: 0 sweeps until the bound holds; N ≥ 1 stops after N whole sweeps,
    /// with no finish
    pub sweeps: u32,
}

impl Default for ProvotParams {
    fn default() -> Self {
        ProvotParams {
            over_relax: OVER_RELAX,
            slack: SLACK,
            max_sweeps: MAX_SWEEPS,
            sweeps: 0,
        }
    }
}

/// What one Provot pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProvotReport {
    /// Gauss–Seidel sweeps, the last one being the one that found nothing to fix when converged
    pub sweeps: u32,
    /// largest strain over the limit left after a fallback; after a limited pass, that of the
    /// first spring in sweep order it left over the bound, a lower bound on the largest (0 when
    /// the sweeps met it)
    pub max_excess: f64,
    /// the bound holds at the end (false when the start-of-step positions were outside it, or a
    /// limited pass stopped with springs over it)
    pub converged: bool,
    /// the blend factor t of the exact fallback, when the sweeps hit their cap
    pub fallback: Option<f64>,
    /// spring checks done (a full sweep checks every constrained spring once)
    pub spring_checks: u64,
    /// springs found beyond the bound and shortened
    pub fixes: u64,
}

/// The constrained springs in sweep order, cached between steps for one cloth and limit.
///
/// On `build_cloth`'s grid the sweep order goes row by row, and within a row family by family
/// (structural x, y, shear ↘, ↙, bending x, y), so each family's springs of a row are one
/// [`kernels::Run`] of consecutive points: the first check of every spring is then a contiguous
/// loop over x/y/z copies. Slots of a run whose spring is torn, missing or pinned at both ends
/// stay in the order empty (never checked over, never fixed, never queued). Any other spring set
/// is swept in grid order (or index order) and checked one spring at a time.
#[derive(Clone, Debug, Default)]
pub struct Provot {
    pub params: ProvotParams,
    /// what the latest [`Provot::run`] did
    pub last: ProvotReport,
    key: Option<CacheKey>,
    limit: f64,
    /// the sweep order's slots: ends, and the Springs index (u32::MAX: a slot without a
    /// constrained spring)
    a: Vec<u32>,
    b: Vec<u32>,
    spring: Vec<u32>,
    /// share of a correction each end takes (0.5 / 0.5, or all of it on the free end)
    wa: Vec<f64>,
    wb: Vec<f64>,
    rest: Vec<f64>,
    /// ((1 + limit + tolerance) · rest)²: longer is fixed, and the bound fails (∞ for an empty
    /// slot)
    tol2: Vec<f64>,
    /// (1 + limit − slack) · rest, where a fix aims
    target: Vec<f64>,
    /// constrained springs (the slots with a finite bound)
    constrained: usize,
    /// the sweep order as runs of consecutive points (empty: checked spring by spring)
    runs: Vec<kernels::Run>,
    /// the rounds' word lists and queues
    order: SweepOrder,
    /// x/y/z copies of the positions for the vector loops, and their per-slot flags
    xyz: [Vec<f64>; 3],
    flags: Vec<u8>,
    /// where the first check writes bits (AVX2), the upper half's on two threads
    upper_round: Vec<u64>,
    /// the swept positions while the fallback blends
    x1: Vec<DVec3>,
    /// the first round's queue: one bit per slot over the bound
    this_round: Vec<u64>,
    /// the grid order's regions: their first slots, and how many are stripes
    regions: (Vec<usize>, usize),
    /// the runs for the single sweep's one pass (`sim.provot_sweeps = 1` on a grid, built
    /// when first needed)
    one: Option<OneSweep>,
}

impl Provot {
    pub fn new(params: ProvotParams) -> Provot {
        Provot {
            params,
            ..Provot::default()
        }
    }

    /// Rebuilds the cached springs if the cloth's springs, pins or the limit changed since the
    /// last call.
    fn refresh(&mut self, cloth: &Cloth, limit: f64) {
        let key = CacheKey::of(cloth);
        if self.key != Some(key) {
            self.build_springs(cloth);
            self.key = Some(key);
            self.limit = f64::NAN;
        }
        if self.limit.to_bits() != limit.to_bits() {
            let (hi, aim) = (
                1.0 + limit + GUARANTEED_TOLERANCE,
                1.0 + limit - self.params.slack,
            );
            let live = |k: usize| self.spring[k] != u32::MAX;
            self.tol2 = (0..self.rest.len())
                .map(|k| {
                    let r = self.rest[k];
                    if live(k) {
                        (hi * r) * (hi * r)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            self.target = self.rest.iter().map(|r| aim * r).collect();
            self.order.set_bounds(&self.tol2, &self.target);
            if let Some(one) = &mut self.one {
                one.set_bounds(&self.tol2, &self.target);
            }
            self.limit = limit;
        }
        if self.params.sweeps == 1 && self.one.is_none() && !self.runs.is_empty() {
            let points = cloth.point_count();
            let (starts, stripes) = (&self.regions.0[..], self.regions.1);
            let mut one = OneSweep::new(points, &self.runs, (starts, stripes), &self.wa, &self.wb);
            one.set_bounds(&self.tol2, &self.target);
            self.one = Some(one);
        }
    }

    fn build_springs(&mut self, cloth: &Cloth) {
        let s = &cloth.springs;
        let (runs, halves, regions, slots) = match grid_slots(cloth, split_of(self.params.sweeps)) {
            Some(grid) => {
                let halves = grid.halves();
                (grid.runs, halves, (grid.starts, grid.stripes), grid.slots)
            }
            None => {
                let order = if s.grid_order().len() == s.len() {
                    s.grid_order().to_vec()
                } else {
                    (0..s.len() as u32).collect()
                };
                (Vec::new(), [order.len(); 2], (vec![0], 1), order)
            }
        };
        self.runs = runs;
        self.regions = regions;
        for v in [&mut self.a, &mut self.b, &mut self.spring] {
            v.clear();
        }
        self.wa.clear();
        self.wb.clear();
        self.rest.clear();
        self.flags.clear();
        // the ends of each slot of a run (slots between regions keep (0, 0))
        let mut ends = vec![(0u32, 0u32); slots.len()];
        for r in &self.runs {
            for i in 0..r.len {
                ends[(r.first + i) as usize] = (r.a + i, r.a + i - r.offset);
            }
        }
        for (slot, &k) in slots.iter().enumerate() {
            let constrained = k != u32::MAX && {
                let k = k as usize;
                let (pa, pb) = (
                    cloth.pinned[s.a()[k] as usize],
                    cloth.pinned[s.b()[k] as usize],
                );
                s.alive()[k] && !(pa && pb)
            };
            if !constrained {
                // an empty slot: kept so the runs stay contiguous
                let (a, b) = ends[slot];
                self.a.push(a);
                self.b.push(b);
                self.spring.push(u32::MAX);
                self.wa.push(0.0);
                self.wb.push(0.0);
                self.rest.push(0.0);
                continue;
            }
            let k = k as usize;
            let (a, b) = (s.a()[k], s.b()[k]);
            assert!(
                self.runs.is_empty() || ends[slot] == (a, b),
                "a run slot holds its spring"
            );
            let (wa, wb) = match (cloth.pinned[a as usize], cloth.pinned[b as usize]) {
                (false, false) => (0.5, 0.5),
                (true, _) => (0.0, 1.0),
                (_, true) => (1.0, 0.0),
            };
            self.a.push(a);
            self.b.push(b);
            self.spring.push(k as u32);
            self.wa.push(wa);
            self.wb.push(wb);
            self.rest.push(s.rest()[k]);
        }
        self.constrained = self.spring.iter().filter(|&&k| k != u32::MAX).count();
        let order: Vec<Slot> = (0..self.a.len())
            .map(|k| Slot {
                a: self.a[k],
                b: self.b[k],
                wa: self.wa[k],
                wb: self.wb[k],
                constrained: self.spring[k] != u32::MAX,
            })
            .collect();
        // the single sweep's one pass reads only the order's per-point lists, not the rounds'
        // per-slot ones (2.7 MB at 50²)
        let merged_max = if self.params.sweeps == 1 {
            0
        } else {
            MERGED_MAX_SLOTS
        };
        self.order = SweepOrder::new(cloth.point_count(), &order, halves, merged_max);
        self.one = None;
    }

    /// `sim.provot_sweeps`: 0, the exact pass (over-relaxed fixes aimed `SLACK` below the limit,
    /// swept until the bound holds); N ≥ 1, the course's pass: plain projections onto the limit
    /// itself, N sweeps at most (over-relaxed or aimed below it, a few sweeps overshoot and
    /// feed the cloth energy: pinned2 under one such sweep flailed at 1.2e3 J).
    pub fn set_sweeps(&mut self, sweeps: u32) {
        if split_of(sweeps) != split_of(self.params.sweeps) {
            // the order splits from another size, or the other way
            self.key = None;
        }
        let exact = ProvotParams::default();
        self.params = if sweeps == 0 {
            exact
        } else {
            ProvotParams {
                over_relax: 1.0,
                slack: 0.0,
                sweeps,
                ..exact
            }
        };
        // the targets follow the slack
        self.limit = f64::NAN;
    }

    /// Runs the pass on `cloth`, taking `cloth.prev` as the start-of-step positions.
    pub fn run(&mut self, cloth: &mut Cloth, limit: f64) -> ProvotReport {
        self.refresh(cloth, limit);
        if self.one_pass() {
            let report = self.one_sweep(&mut cloth.pos);
            self.last = report;
            return report;
        }
        let mut report = ProvotReport::default();
        self.first_check(&mut cloth.pos, &mut report);
        let limited = self.params.sweeps > 0;
        let params = SweepParams {
            over_relax: self.params.over_relax,
            max_sweeps: if limited {
                self.params.sweeps
            } else {
                self.params.max_sweeps
            },
            whole_sweeps: limited,
        };
        let swept = self
            .order
            .sweep(&mut cloth.pos, &mut self.this_round, params);
        report.sweeps = swept.sweeps.max(1);
        // a slot `first_check` flagged is counted twice (its first check and the round's)
        report.spring_checks += swept.checks;
        report.fixes = swept.fixes;
        if swept.converged {
            report.converged = true;
            self.last = report;
            return report;
        }
        // the cap: blend back towards the start of the step, which is inside the bound (a
        // limited pass reports what it reached instead)
        report.max_excess = if limited {
            self.left_over_excess(&cloth.pos)
        } else {
            report.fallback = self.fallback(cloth);
            self.excess(&cloth.pos)
        };
        report.converged = report.max_excess <= GUARANTEED_TOLERANCE;
        self.last = report;
        report
    }

    /// The first check of every slot into `this_round`: over x/y/z copies of the positions where
    /// the order is in runs, else spring by spring.
    fn first_check(&mut self, pos: &mut [DVec3], report: &mut ProvotReport) {
        let words = self.a.len().div_ceil(64);
        self.this_round.clear();
        self.this_round.resize(words, 0);
        report.spring_checks = self.constrained as u64;
        if self.runs.is_empty() {
            for k in 0..self.a.len() {
                let (a, b) = (self.a[k] as usize, self.b[k] as usize);
                if pos[b].distance_squared(pos[a]) > self.tol2[k] {
                    self.this_round[k / 64] |= 1 << (k % 64);
                }
            }
            return;
        }
        let n = pos.len();
        // on two threads: each half of the points, then each half of the runs (every point and
        // every slot is computed by one call of the same code, so the bits do not depend on it)
        let parallel = !self.order.regions()[1].is_empty() && rayon::current_num_threads() > 1;
        let half = if parallel { n / 2 } else { n };
        for v in &mut self.xyz {
            v.resize(n, 0.0);
        }
        let [x, y, z] = &mut self.xyz;
        let (x0, x1) = x.split_at_mut(half);
        let (y0, y1) = y.split_at_mut(half);
        let (z0, z1) = z.split_at_mut(half);
        let (p0, p1) = pos.split_at_mut(half);
        if parallel {
            par::join(
                || kernels::split(p0, [x0, y0, z0]),
                || kernels::split(p1, [x1, y1, z1]),
            );
        } else {
            kernels::split(p0, [x0, y0, z0]);
        }
        let [x, y, z] = &self.xyz;
        let total = self.runs.last().map_or(0, |r| r.first + r.len) as usize;
        let mid = if parallel {
            self.runs
                .partition_point(|r| (r.first as usize) < total / 2)
        } else {
            self.runs.len()
        };
        let split_slot = self.runs.get(mid).map_or(total, |r| r.first as usize);
        let tol2 = &self.tol2;
        let (r0, r1) = self.runs.split_at(mid);
        #[cfg(target_arch = "x86_64")]
        if crate::sim::kernels::vector::widest_is_avx2() {
            let round = &mut self.this_round;
            if parallel {
                // the halves' bits meet inside a word: one bitset each, then ORed
                let upper = &mut self.upper_round;
                upper.clear();
                upper.resize(words, 0);
                par::join(
                    || kernels::over_limit_bits([x, y, z], r0, tol2, round),
                    || kernels::over_limit_bits([x, y, z], r1, tol2, upper),
                );
                for (w, u) in round.iter_mut().zip(upper.iter()) {
                    *w |= u;
                }
            } else {
                kernels::over_limit_bits([x, y, z], r0, tol2, round);
            }
            return;
        }
        self.flags.resize(self.a.len(), 0);
        let (f0, f1) = self.flags.split_at_mut(split_slot);
        if parallel {
            par::join(
                || kernels::over_limit([x, y, z], r0, tol2, f0, 0),
                || kernels::over_limit([x, y, z], r1, tol2, f1, split_slot),
            );
        } else {
            kernels::over_limit([x, y, z], r0, tol2, f0, 0);
        }
        kernels::pack(&self.flags, &mut self.this_round);
    }
}

/// Largest strain over the limit of any spring the pass can fix (the check tests and `check` use).
pub fn max_excess_strain(cloth: &Cloth, limit: f64) -> f64 {
    let s = &cloth.springs;
    (0..s.len())
        .filter(|&k| {
            s.alive()[k] && !(cloth.pinned[s.a()[k] as usize] && cloth.pinned[s.b()[k] as usize])
        })
        .map(|k| {
            let l = cloth.pos[s.a()[k] as usize].distance(cloth.pos[s.b()[k] as usize]);
            (l / s.rest()[k] - (1.0 + limit)).max(0.0)
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests;
