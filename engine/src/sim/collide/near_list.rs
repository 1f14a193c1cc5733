//! A Verlet list (the molecular-dynamics neighbour list) over the spatial hash: the pairs closer
//! than reach + skin, found by the hash, are kept while no point has moved skin / 2 (apart from
//! a motion all share) since they were found; a step then tests only those, and finds exactly
//! the pairs closer than the reach.
//!
//! Two points closer than the reach now were closer than reach + skin when the list was made,
//! since neither has moved skin / 2 apart from a motion they share (the triangle inequality); so
//! every pair is on the list, and its exact distance decides. Any change of positions counts,
//! whatever made it (a step, a collision, an edit between steps, a reset), because the test
//! compares the positions themselves with those the list was made from. A cloth falling as a
//! whole, resting or folding slowly keeps its list for tens of steps.
//!
//! A step's list need not be made from positions the points ever had: any anchor works, as long
//! as the points are within the tolerance of it when the list is used. So a stepping cloth's
//! next list is made ahead ([`NearList::refresh_ahead`]), from where the points will be
//! [`LOOK_AHEAD`] steps on at their present velocities, while the list in use still holds; on
//! two threads the other worker makes it while this one steps.

use glam::DVec3;

use crate::sim::collide::spatial_hash::NearPair;
use crate::sim::collide::SpatialHash;
use crate::sim::kernels::near::PairList;
use crate::sim::kernels::vector::displacement_box;

/// The skin as a fraction of the reach: a wider one keeps the list longer but lists more pairs
/// (0.5 was the fastest of 0.25, 0.5 and 1.0 on labs/self_collision.toml).
pub const SKIN: f64 = 0.5;

/// Steps ahead that [`NearList::refresh_ahead`] makes the next list: it is built from where the
/// points will be then if each keeps its last step's motion, and taken up that many steps later
/// (on two threads, built by the other one meanwhile).
pub const LOOK_AHEAD: u64 = 5;

/// The pairs closer than a reach, from a list remade only when points have moved far enough.
#[derive(Debug, Default)]
pub struct NearList {
    /// the list in use
    list: List,
    /// the next list, made ahead by `refresh_ahead`
    pending: Option<Pending>,
    /// a list's buffers to make the next one in
    spare: Option<List>,
    /// calls of `refresh` and `refresh_ahead` so far
    calls: u64,
    /// the list in use's offset bound (see `List::offset`) at the last call; None when the list
    /// in use changed since, so two offsets of one list make its rate
    last_offset: Option<f64>,
    /// times a list was made
    pub builds: u64,
    /// of those, the lists made ahead and taken up
    pub made_ahead: u64,
}

/// One list: the pairs of `anchor` closer than reach + skin.
#[derive(Clone, Debug, Default)]
struct List {
    hash: SpatialHash,
    /// the reach the list was made for (0 when there is none)
    reach: f64,
    /// how far any point may have moved since `anchor`, apart from the motion all points share
    /// (see `offset`), squared; negative when the list must be remade every time
    tolerance2: f64,
    /// the positions the list was made from
    anchor: Vec<DVec3>,
    /// every pair closer than reach + skin at `anchor`, in the hash's order
    candidates: PairList,
}

/// A list being made ahead, and the call from which it may be used.
#[derive(Debug)]
struct Pending {
    from_call: u64,
    reach: f64,
    job: Job,
}

#[derive(Debug)]
enum Job {
    Done(Box<List>),
    /// building on another worker of the pool
    Running(std::sync::mpsc::Receiver<List>),
}

impl Job {
    /// The list, waiting for it (and doing the pool's other work meanwhile) if it is still
    /// being made.
    fn wait(self) -> List {
        match self {
            Job::Done(list) => *list,
            Job::Running(rx) => loop {
                match rx.try_recv() {
                    Ok(list) => break list,
                    Err(std::sync::mpsc::TryRecvError::Empty) => {
                        if rayon::yield_now() != Some(rayon::Yield::Executed) {
                            std::hint::spin_loop();
                        }
                    }
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                        panic!("the list made ahead was lost (its build panicked)")
                    }
                }
            },
        }
    }
}

impl List {
    /// Remakes the list from its `anchor` (set by the caller) for `reach`.
    fn make(&mut self, reach: f64, cell_size: fn(f64) -> f64, par_min: usize) {
        let skin = SKIN * reach;
        let wide = reach + skin;
        self.hash.build(&self.anchor, cell_size(wide));
        self.candidates.clear(self.anchor.len());
        let candidates = &mut self.candidates;
        self.hash
            .for_each_pair(wide, par_min, |p| candidates.push(p.a, p.b));
        // Rounding: a displacement just under the tolerance, a distance just under the reach and
        // the list's own distance test each carry a few ulps of the coordinates; the tolerance
        // gives up 1e-6 of the skin and 1e-12 of the largest coordinate, far more than that.
        // Coordinates so large that nothing is left (or not finite) leave no tolerance: the list
        // is remade every step, which is the hash's own search.
        let largest = self
            .anchor
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
        let tolerance = 0.5 * skin * (1.0 - 1e-6) - largest * 1e-12;
        self.tolerance2 = if tolerance > 0.0 {
            tolerance * tolerance
        } else {
            -1.0
        };
        self.reach = reach;
    }

    /// How far the points of `pos` are from `anchor`, apart from a motion all points share, as
    /// a bound on every point's offset, squared; None when it is not finite.
    ///
    /// A pair's distance changes by at most |Δa − Δb| ≤ |Δa − c| + |Δb − c| for any c, so what
    /// counts is each displacement Δ from a common c: with c the centre of the displacements'
    /// bounding box, half its diagonal bounds them all. A cloth falling or sliding as a whole
    /// keeps its list.
    fn offset(&self, pos: &[DVec3]) -> Option<f64> {
        let (lo, hi, finite) = displacement_box(pos, &self.anchor);
        finite.then(|| 0.25 * (hi - lo).length_squared())
    }

    /// The offset bound of `pos` (see [`offset`](Self::offset)) when the list holds every pair
    /// of `pos` closer than `reach`: it was made for that reach and these points, and none has
    /// moved more than the tolerance from `anchor`. None otherwise (on NaN, and always when
    /// there is no tolerance).
    fn holds(&self, pos: &[DVec3], reach: f64) -> Option<f64> {
        if reach != self.reach || pos.len() != self.anchor.len() {
            return None;
        }
        self.offset(pos).filter(|&o| o < self.tolerance2)
    }
}

impl NearList {
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes sure the list holds every pair of `pos` closer than `reach` (remaking it from the
    /// hash, with cells of `cell_size(reach + skin)`, when some point has moved too far or the
    /// reach or the points changed); returns whether it was remade. `par_min` as in
    /// [`SpatialHash::for_each_pair`].
    pub fn refresh(
        &mut self,
        pos: &[DVec3],
        reach: f64,
        cell_size: fn(f64) -> f64,
        par_min: usize,
    ) -> bool {
        self.calls += 1;
        self.pending = None;
        self.last_offset = None;
        if self.list.holds(pos, reach).is_some() {
            return false;
        }
        self.remake(pos, reach, cell_size, par_min);
        true
    }

    /// [`refresh`](Self::refresh) for positions that move step by step (`prev` the positions a
    /// step before `pos`), with the next list made ahead.
    ///
    /// When the offset bound of the list in use, growing at its last step's rate, would pass
    /// the tolerance within [`LOOK_AHEAD`] + 1 steps, the next list is made from where every
    /// point will be [`LOOK_AHEAD`] steps on if it keeps its last step's motion (any positions
    /// make a valid list: what counts is how far the points are from them when it is used). It
    /// is taken up [`LOOK_AHEAD`] calls later if it holds then, or earlier when the list in use
    /// stops holding; a list that holds neither way is remade from `pos` at once. On a pool of
    /// two or more threads the list ahead is made on another worker, so the calling thread only
    /// waits for it if it is not done by the time it is needed. Which lists are used when
    /// depends on the positions alone: the same on any number of threads.
    pub fn refresh_ahead(
        &mut self,
        pos: &[DVec3],
        prev: &[DVec3],
        reach: f64,
        cell_size: fn(f64) -> f64,
    ) -> bool {
        assert_eq!(pos.len(), prev.len(), "positions a step apart");
        self.calls += 1;
        let call = self.calls;
        if self.pending.as_ref().is_some_and(|p| p.reach != reach) {
            self.pending = None;
        }
        let mut changed = false;
        let mut offset = self.list.holds(pos, reach);
        let due = self.pending.as_ref().is_some_and(|p| call >= p.from_call);
        if due || (offset.is_none() && self.pending.is_some()) {
            let pending = self.pending.take().expect("a list ahead");
            let next = pending.job.wait();
            match next.holds(pos, reach) {
                Some(o) => {
                    self.spare = Some(std::mem::replace(&mut self.list, next));
                    (offset, changed) = (Some(o), true);
                    self.last_offset = None;
                    self.made_ahead += 1;
                }
                None => self.spare = Some(next),
            }
        }
        let Some(offset) = offset else {
            self.remake(pos, reach, cell_size, usize::MAX);
            self.last_offset = None;
            return true;
        };
        // the offset bound's growth at its last step's rate (distances, not their squares)
        let now = offset.sqrt();
        let rate = self
            .last_offset
            .map_or(0.0, |last| (now - last.sqrt()).max(0.0));
        self.last_offset = Some(offset);
        let tolerance = self.list.tolerance2.max(0.0).sqrt();
        if self.pending.is_none() && now + (LOOK_AHEAD + 1) as f64 * rate >= tolerance {
            self.make_ahead(pos, prev, reach, cell_size, call + LOOK_AHEAD);
        }
        changed
    }

    /// Remakes the list in use from `pos` now.
    fn remake(&mut self, pos: &[DVec3], reach: f64, cell_size: fn(f64) -> f64, par_min: usize) {
        self.list.anchor.clear();
        self.list.anchor.extend_from_slice(pos);
        self.list.make(reach, cell_size, par_min);
        self.builds += 1;
    }

    /// Starts the list for `from_call`, from `pos` moved on by LOOK_AHEAD times `pos − prev`.
    fn make_ahead(
        &mut self,
        pos: &[DVec3],
        prev: &[DVec3],
        reach: f64,
        cell_size: fn(f64) -> f64,
        from_call: u64,
    ) {
        let mut next = self.spare.take().unwrap_or_default();
        let ahead = LOOK_AHEAD as f64;
        next.anchor.clear();
        next.anchor
            .extend(pos.iter().zip(prev).map(|(&p, &q)| p + (p - q) * ahead));
        self.builds += 1;
        let job = if rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1 {
            let (tx, rx) = std::sync::mpsc::channel();
            rayon::spawn(move || {
                next.make(reach, cell_size, usize::MAX);
                // the stepper may be gone by now; then nobody wants the list
                let _ = tx.send(next);
            });
            Job::Running(rx)
        } else {
            next.make(reach, cell_size, usize::MAX);
            Job::Done(Box::new(next))
        };
        self.pending = Some(Pending {
            from_call,
            reach,
            job,
        });
    }

    /// Calls `f` once for every pair of `pos` closer than the reach of the last
    /// [`refresh`](Self::refresh) (which must have been given these positions), with
    /// `d = pos[a] − pos[b]`, in the order of the list: the hash's order when it was made.
    pub fn for_each_pair(&self, pos: &[DVec3], mut f: impl FnMut(&NearPair)) {
        assert_eq!(pos.len(), self.list.anchor.len(), "refresh first");
        let r2 = self.list.reach * self.list.reach;
        self.list.candidates.scan(pos, r2, |a, b, d| {
            f(&NearPair {
                a,
                b,
                d,
                d2: d.length_squared(),
            })
        });
    }

    /// The reach of the last [`refresh`](Self::refresh).
    pub fn reach(&self) -> f64 {
        self.list.reach
    }

    /// Pairs on the list (closer than reach + skin when it was made).
    pub fn candidates(&self) -> usize {
        self.list.candidates.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::build::SplitMix64;
    use crate::sim::collide::spatial_hash::brute_force_pairs;

    /// The pairs the list reports, as (lower, higher) index, sorted.
    fn listed(near: &NearList, pos: &[DVec3]) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        near.for_each_pair(pos, |p| {
            assert_eq!(p.d, pos[p.a as usize] - pos[p.b as usize]);
            assert_eq!(p.d2, p.d.length_squared());
            out.push((p.a.min(p.b), p.a.max(p.b)));
        });
        out.sort_unstable();
        out
    }

    /// 400 points strewn over a 0.5 × 0.5 × 0.1 box.
    fn scattered(rng: &mut SplitMix64) -> Vec<DVec3> {
        (0..400)
            .map(|_| {
                DVec3::new(
                    rng.uniform(0.0, 0.5),
                    rng.uniform(0.0, 0.5),
                    rng.uniform(0.0, 0.1),
                )
            })
            .collect()
    }

    #[test]
    fn the_list_finds_the_brute_force_pairs_as_points_wander() {
        let mut rng = SplitMix64(7);
        let reach = 0.05;
        let mut pos = scattered(&mut rng);
        let mut near = NearList::new();
        let steps = 300u64;
        for step in 0..steps {
            // small random steps, all points drifting together, now and then one point thrown
            // across the box
            let drift = DVec3::new(0.003, -0.002, 0.001);
            for p in &mut pos {
                *p +=
                    drift + DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0) * 4e-4;
            }
            if step % 97 == 50 {
                pos[step as usize % 400] += DVec3::new(0.3, 0.1, 0.0);
            }
            near.refresh(&pos, reach, |r| 2.0 * r, 64);
            let expect = brute_force_pairs(&pos, reach);
            assert_eq!(listed(&near, &pos), expect, "step {step}");
        }
        assert!(near.candidates() > 0);
        // kept for many steps at a time (the drift alone never remakes it), remade after jumps
        assert!(
            near.builds >= 3 && near.builds < steps / 5,
            "{} builds",
            near.builds
        );
    }

    /// Points sheared steadily (each its own velocity) with a little jitter and, now and then,
    /// one thrown across the box: the first positions and `steps` more, one step apart.
    fn wandering(seed: u64, steps: usize) -> Vec<Vec<DVec3>> {
        let mut rng = SplitMix64(seed);
        let mut pos = scattered(&mut rng);
        let mut out = vec![pos.clone()];
        for step in 0..steps {
            // a steady shear (each point its own velocity, as a folding sheet's) plus jitter
            for (k, p) in pos.iter_mut().enumerate() {
                let v = DVec3::new(0.003, -0.002, 0.001) * (1.0 + (k % 7) as f64 * 0.05);
                *p += v + DVec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 0.0) * 1e-4;
            }
            if step % 97 == 50 {
                pos[step % 400] += DVec3::new(0.3, 0.1, 0.0);
            }
            out.push(pos.clone());
        }
        out
    }

    /// Every step's reported pairs, in the list's order, through `refresh_ahead` on a pool of
    /// `threads`, and the list's counts (builds, lists made ahead and taken up).
    fn ahead_on(
        threads: usize,
        frames: &[Vec<DVec3>],
        reach: f64,
    ) -> (Vec<Vec<(u32, u32)>>, u64, u64) {
        crate::sim::par::with_threads(threads, || {
            let mut near = NearList::new();
            let mut seen = Vec::new();
            for w in frames.windows(2) {
                near.refresh_ahead(&w[1], &w[0], reach, |r| 2.0 * r);
                let mut pairs = Vec::new();
                near.for_each_pair(&w[1], |p| pairs.push((p.a, p.b)));
                seen.push(pairs);
            }
            (seen, near.builds, near.made_ahead)
        })
        .unwrap()
    }

    #[test]
    fn lists_made_ahead_find_the_brute_force_pairs_in_the_same_order_on_one_and_two_threads() {
        let reach = 0.05;
        let frames = wandering(7, 300);
        let (one, builds, ahead) = ahead_on(1, &frames, reach);
        for (step, (pairs, w)) in one.iter().zip(frames.windows(2)).enumerate() {
            let mut found: Vec<(u32, u32)> =
                pairs.iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
            found.sort_unstable();
            assert_eq!(found, brute_force_pairs(&w[1], reach), "step {step}");
        }
        // the shear remakes the list every few tens of steps, ahead; each of the three jumps
        // remakes it at once (and the list then ahead may be made for nothing)
        assert!((5..300 / 5).contains(&builds), "{builds} builds");
        assert!(
            ahead >= 5 && builds - ahead <= 2 * 3,
            "{ahead} of {builds} made ahead"
        );
        // on two threads the lists ahead are made by the other worker: the same lists at the
        // same steps, so the same pairs in the same order
        let (two, builds2, ahead2) = ahead_on(2, &frames, reach);
        assert_eq!((builds2, ahead2), (builds, ahead));
        assert!(
            one == two,
            "the pairs' order differs between one and two threads"
        );
    }

    #[test]
    fn a_plain_refresh_drops_the_list_made_ahead() {
        let reach = 0.05;
        let frames = wandering(3, 60);
        let mut near = NearList::new();
        for w in frames.windows(2) {
            near.refresh_ahead(&w[1], &w[0], reach, |r| 2.0 * r);
        }
        // a new reach: remade now, from these positions, whatever was ahead
        let last = frames.last().unwrap();
        assert!(near.refresh(last, 0.03, |r| 2.0 * r, usize::MAX));
        assert!(near.pending.is_none());
        assert_eq!(listed(&near, last), brute_force_pairs(last, 0.03));
    }

    #[test]
    fn a_new_reach_or_new_points_remake_the_list() {
        let pos: Vec<DVec3> = (0..50)
            .map(|i| DVec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        let mut near = NearList::new();
        assert!(near.refresh(&pos, 0.015, |r| 2.0 * r, usize::MAX));
        assert!(!near.refresh(&pos, 0.015, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &pos).len(), 49);
        // a wider reach: the second neighbours too
        assert!(near.refresh(&pos, 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &pos), brute_force_pairs(&pos, 0.025));
        // fewer points
        assert!(near.refresh(&pos[..10], 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(
            listed(&near, &pos[..10]),
            brute_force_pairs(&pos[..10], 0.025)
        );
        // a point gone non-finite: remade, every step
        let mut bad = pos.clone();
        bad[3].y = f64::NAN;
        assert!(near.refresh(&bad, 0.025, |r| 2.0 * r, usize::MAX));
        assert!(near.refresh(&bad, 0.025, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &bad), brute_force_pairs(&bad, 0.025));
    }

    #[test]
    fn a_shared_motion_keeps_the_list_and_a_relative_one_remakes_it() {
        let pos: Vec<DVec3> = (0..100)
            .map(|i| DVec3::new((i % 10) as f64 * 0.01, (i / 10) as f64 * 0.01, 0.0))
            .collect();
        let mut near = NearList::new();
        let reach = 0.012;
        near.refresh(&pos, reach, |r| 2.0 * r, usize::MAX);
        // the whole sheet moved a metre: the same pairs, no new list
        let moved: Vec<DVec3> = pos
            .iter()
            .map(|p| *p + DVec3::new(1.0, -2.0, 0.5))
            .collect();
        assert!(!near.refresh(&moved, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &moved), brute_force_pairs(&moved, reach));
        // one point moved half a skin against the rest: each is within a quarter skin of the
        // displacements' centre, so the list still holds
        let mut nudged = moved.clone();
        nudged[0].y += 0.5 * SKIN * reach;
        assert!(!near.refresh(&nudged, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(listed(&near, &nudged), brute_force_pairs(&nudged, reach));
        // more than a skin: a new list, with the pairs it now makes
        let mut squeezed = moved.clone();
        squeezed[0].y += 1.2 * SKIN * reach;
        assert!(near.refresh(&squeezed, reach, |r| 2.0 * r, usize::MAX));
        assert_eq!(
            listed(&near, &squeezed),
            brute_force_pairs(&squeezed, reach)
        );
        assert_ne!(
            brute_force_pairs(&squeezed, reach),
            brute_force_pairs(&moved, reach)
        );
    }
}
