//! Tests of `constraints`.

use std::ops::ControlFlow;

use super::order::ONE_SWEEP_STRIPES;
use super::*;
use crate::lab::Lab;
use crate::sim::build::{build_cloth, SplitMix64};
use crate::sim::kernels::sweep::WordBits;

const LIMIT: f64 = 0.1;

fn cloth(nx: usize, ny: usize, pinned: Vec<[usize; 2]>) -> Cloth {
    let mut lab = Lab::default();
    (lab.cloth.nx, lab.cloth.ny, lab.cloth.pinned) = (nx, ny, pinned);
    build_cloth(&lab)
}

/// Moves every free point by a seeded random offset of up to `amount` metres per axis.
fn shake(cloth: &mut Cloth, amount: f64, seed: u64) {
    let mut rng = SplitMix64(seed);
    for k in 0..cloth.point_count() {
        if !cloth.pinned[k] {
            let r = DVec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            cloth.pos[k] += r * amount;
        }
    }
}

#[test]
fn the_fallback_blends_to_the_exact_root_and_meets_the_bound() {
    // one structural spring: a pinned end at the origin, the free end pulled 50 % past rest
    // (and off to the side) by a step the sweeps are not allowed to fix
    let mut c = cloth(2, 1, vec![[0, 0]]);
    let rest = c.springs.rest()[0];
    let (a, b) = (c.springs.a()[0] as usize, c.springs.b()[0] as usize);
    let free = if c.pinned[a] { b } else { a };
    let pin = a + b - free;
    let x0 = c.pos[free];
    let step = (x0 - c.pos[pin]) * 0.5 + DVec3::new(0.0, 0.3 * rest, 0.0);
    c.prev = c.pos.clone();
    c.pos[free] = x0 + step;
    let mut p = Provot::default();
    p.refresh(&c, LIMIT);
    let t = p.fallback(&mut c).expect("x0 is feasible");
    // the root of |d0 + t·step| = (1 + limit + tol·(1 − 1e-6))·rest, solved by bisection
    let d0 = x0 - c.prev[pin];
    let l = (1.0 + LIMIT + GUARANTEED_TOLERANCE * (1.0 - 1e-6)) * rest;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (d0 + step * mid).length() <= l {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    assert!((t - lo).abs() < 1e-12, "t = {t}, bisection {lo}");
    assert!(t > 0.1 && t < 0.5, "t = {t}");
    assert_eq!(c.pos[free], x0 + t * step);
    assert_eq!(c.pos[pin], c.prev[pin], "the pin stays");
    assert!(max_excess_strain(&c, LIMIT) <= GUARANTEED_TOLERANCE);
}

#[test]
fn the_fallback_keeps_a_shaken_cloth_within_the_bound_when_the_sweeps_may_not_finish() {
    let mut c = cloth(8, 8, vec![[0, 7], [7, 7]]);
    c.prev = c.pos.clone();
    shake(&mut c, 0.02, 7);
    assert!(
        max_excess_strain(&c, LIMIT) > 0.1,
        "the shake breaks the bound"
    );
    let mut p = Provot::new(ProvotParams {
        max_sweeps: 1,
        ..ProvotParams::default()
    });
    let r = p.run(&mut c, LIMIT);
    let t = r.fallback.expect("one sweep cannot fix it");
    assert!((0.0..1.0).contains(&t));
    assert!(r.converged);
    assert!(max_excess_strain(&c, LIMIT) <= GUARANTEED_TOLERANCE);
}

#[test]
fn a_start_outside_the_bound_is_reported_not_hidden() {
    let mut c = cloth(6, 6, vec![[0, 5], [5, 5]]);
    shake(&mut c, 0.05, 3);
    c.prev = c.pos.clone();
    shake(&mut c, 0.01, 4);
    let mut p = Provot::new(ProvotParams {
        max_sweeps: 1,
        ..ProvotParams::default()
    });
    let r = p.run(&mut c, LIMIT);
    assert_eq!(r.fallback, None);
    assert!(!r.converged);
    assert!(r.max_excess > GUARANTEED_TOLERANCE);
}

#[test]
fn the_default_pass_meets_the_bound_on_a_shaken_cloth() {
    let mut c = cloth(12, 10, vec![[0, 9], [11, 9]]);
    c.prev = c.pos.clone();
    shake(&mut c, 0.01, 11);
    let r = Provot::default().run(&mut c, LIMIT);
    assert!(r.converged && r.fallback.is_none(), "{r:?}");
    assert!(max_excess_strain(&c, LIMIT) <= GUARANTEED_TOLERANCE);
}

/// One Gauss–Seidel sweep over the slots `order`, spring by spring, as PHYSICS.md writes it
/// (with the pass's over-relaxation and targets): the fixes.
fn plain_sweep(p: &Provot, pos: &mut [DVec3], order: impl Iterator<Item = usize>) -> u32 {
    let mut fixes = 0;
    for k in order {
        let (a, b) = (p.a[k] as usize, p.b[k] as usize);
        let d = pos[b] - pos[a];
        let l2 = d.length_squared();
        if l2 > p.tol2[k] {
            let l = l2.sqrt();
            let c = d * (p.params.over_relax * (l - p.target[k]) / l);
            pos[a] += c * p.wa[k];
            pos[b] += c * -p.wb[k];
            fixes += 1;
        }
    }
    fixes
}

/// Alternating full sweeps over the slots `range` of the sweep order until one fixes
/// nothing, the plain form of the worklist: the sweeps and the fixes.
fn full_sweeps(p: &Provot, pos: &mut [DVec3], range: std::ops::Range<usize>) -> (u32, u32) {
    let mut fixes = 0;
    for sweep in 1.. {
        let fixed = if sweep % 2 == 1 {
            plain_sweep(p, pos, range.clone())
        } else {
            plain_sweep(p, pos, range.clone().rev())
        };
        fixes += fixed;
        if fixed == 0 {
            return (sweep, fixes);
        }
    }
    unreachable!()
}

#[test]
fn the_worklist_moves_every_point_exactly_as_full_sweeps_do() {
    let mut c = cloth(15, 11, vec![[0, 10], [14, 10], [7, 0]]);
    c.prev = c.pos.clone();
    shake(&mut c, 0.012, 5);
    let mut p = Provot::default();
    let mut reference = c.pos.clone();
    p.refresh(&c, LIMIT);
    assert!(
        p.order.regions()[1].is_empty(),
        "a small grid is one region"
    );
    let (sweeps, _) = full_sweeps(&p, &mut reference, 0..p.a.len());
    let r = p.run(&mut c, LIMIT);
    assert!(sweeps >= 3, "the shake needs several sweeps ({sweeps})");
    assert_eq!(r.sweeps, sweeps);
    assert!(r.spring_checks < sweeps as u64 * p.a.len() as u64);
    assert_eq!(c.pos, reference);
}

#[test]
fn a_split_grid_moves_every_point_exactly_as_full_sweeps_of_halves_then_band_do() {
    // 80 × 60 points: swept as two halves and the band between them
    const { assert!(80 * 60 >= SPLIT_MIN_POINTS) };
    let mut c = cloth(80, 60, vec![[0, 59], [79, 59], [40, 0]]);
    c.prev = c.pos.clone();
    shake(&mut c, 0.01, 8);
    let mut p = Provot::default();
    p.refresh(&c, LIMIT);
    let slots = |r: &std::ops::Range<usize>| r.start * 64..(r.end * 64).min(p.a.len());
    let [left, right, band] = p.order.regions().clone().map(|r| slots(&r));
    assert!(!right.is_empty() && !band.is_empty());
    // every constrained spring is in one region, the band's cross the middle column
    let constrained: usize = [&left, &right, &band]
        .iter()
        .map(|r| (*r).clone().filter(|&k| p.spring[k] != u32::MAX).count())
        .sum();
    assert_eq!(constrained, p.constrained);
    for k in band.clone().filter(|&k| p.spring[k] != u32::MAX) {
        let (ia, ib) = (p.a[k] as usize % 80, p.b[k] as usize % 80);
        assert!(ia.min(ib) < 40 && ia.max(ib) >= 40, "band slot {k}");
    }
    let mut reference = c.pos.clone();
    let mut band_fixes = 0;
    loop {
        full_sweeps(&p, &mut reference, left.clone());
        full_sweeps(&p, &mut reference, right.clone());
        let (_, fixes) = full_sweeps(&p, &mut reference, band.clone());
        band_fixes += fixes;
        if fixes == 0 {
            break;
        }
    }
    assert!(band_fixes > 0, "the band had work to do");
    let r = p.run(&mut c, LIMIT);
    assert!(r.converged && r.sweeps >= 3, "{r:?}");
    assert_eq!(c.pos, reference);
    assert!(max_excess_strain(&c, LIMIT) <= GUARANTEED_TOLERANCE);
}

#[test]
fn a_fix_queues_exactly_the_springs_at_the_ends_it_moves_split_by_order_and_region() {
    // a split grid (halves and band) with pins on the top edge and in the middle, so some
    // slots have a pinned end that a fix does not move
    let mut c = cloth(80, 60, vec![[0, 59], [79, 59], [40, 30], [39, 30]]);
    c.springs.kill(17);
    let mut p = Provot::default();
    p.refresh(&c, LIMIT);
    assert!(!p.order.regions()[2].is_empty(), "a band");
    let region = |k: usize| p.order.regions().iter().position(|r| r.contains(&(k / 64)));
    let live = |k: usize| p.spring[k] != u32::MAX;
    // the slots of some entries of a point's word list, masked
    let slots = |entries: &[WordBits], mask: u64| -> Vec<usize> {
        entries
            .iter()
            .flat_map(|e| {
                let (w, bits) = (e.word as usize, e.bits & mask);
                (0..64)
                    .filter(move |b| bits >> b & 1 == 1)
                    .map(move |b| w * 64 + b)
            })
            .collect()
    };
    // every point's constrained springs, as the plain pass walked them
    let mut at: Vec<Vec<usize>> = vec![Vec::new(); c.point_count()];
    for s in (0..p.a.len()).filter(|&s| live(s)) {
        at[p.a[s] as usize].push(s);
        at[p.b[s] as usize].push(s);
    }
    let (mut pinned_ends, mut with_elsewhere) = (0, 0);
    for k in (0..p.a.len()).filter(|&k| live(k)) {
        // what the plain pass would queue: every spring at a moving end but k itself
        let mut want: Vec<usize> = Vec::new();
        let mut got: Vec<usize> = Vec::new();
        let ends = [(p.a[k], p.wa[k]), (p.b[k], p.wb[k])];
        for (end, &(point, w)) in ends.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let point = point as usize;
            want.extend(at[point].iter().filter(|&&s| s != k));
            let list = p.order.point_list(point);
            let cuts = p.order.cuts_of(k)[end];
            let (first, own, last) = (
                cuts.own_first as usize,
                cuts.own as usize,
                cuts.own_end as usize,
            );
            let bit = k % 64;
            let (after_k, before_k) = ((!1u64) << bit, (1u64 << bit) - 1);
            let own = &list[own..own + 1];
            assert_eq!(own[0].word as usize, k / 64, "slot {k}");
            let after = [
                slots(own, after_k),
                slots(&list[cuts.own as usize + 1..last], !0),
            ];
            let before = [
                slots(&list[first..cuts.own as usize], !0),
                slots(own, before_k),
            ];
            let elsewhere = [slots(&list[..first], !0), slots(&list[last..], !0)];
            let (after, before, elsewhere) = (after.concat(), before.concat(), elsewhere.concat());
            assert!(
                after.iter().all(|&s| s > k && region(s) == region(k)),
                "slot {k}"
            );
            assert!(
                before.iter().all(|&s| s < k && region(s) == region(k)),
                "slot {k}"
            );
            assert!(
                elsewhere.iter().all(|&s| region(s) != region(k)),
                "slot {k}"
            );
            with_elsewhere += !elsewhere.is_empty() as usize;
            got.extend([after, before, elsewhere].concat());
        }
        want.sort_unstable();
        got.sort_unstable();
        want.dedup();
        got.dedup();
        assert_eq!(got, want, "slot {k}");
        pinned_ends += (p.wa[k] == 0.0 || p.wb[k] == 0.0) as usize;
    }
    assert!(pinned_ends > 0 && with_elsewhere > 0);
}

#[test]
fn a_fix_queues_from_one_list_exactly_the_springs_at_its_moving_ends_cut_at_its_region() {
    // pins on the top edge and one inside, so some slots have an end a fix does not move; a grid
    // swept as one region and one split into halves and band (a limited pass splits from fewer
    // points, so the split grid is small enough for merged lists)
    for (nx, ny) in [(20, 15), (64, 40)] {
        let mut c = cloth(
            nx,
            ny,
            vec![[0, ny - 1], [nx - 1, ny - 1], [nx / 2 - 1, ny / 2]],
        );
        c.springs.kill(5);
        // two sweeps: the worklist on halves of rows (a single sweep is one pass, no worklist)
        let mut p = Provot::default();
        p.set_sweeps(2);
        p.refresh(&c, LIMIT);
        let regions = p.order.regions().clone();
        assert_eq!(
            regions[1].is_empty(),
            nx * ny < LIMITED_SPLIT_MIN_POINTS,
            "{nx}×{ny}"
        );
        let region = |w: usize| regions.iter().position(|r| r.contains(&w));
        let live = |k: usize| p.spring[k] != u32::MAX;
        let mut at: Vec<Vec<usize>> = vec![Vec::new(); c.point_count()];
        for s in (0..p.a.len()).filter(|&s| live(s)) {
            at[p.a[s] as usize].push(s);
            at[p.b[s] as usize].push(s);
        }
        let (mut pinned_ends, mut elsewhere) = (0, 0);
        for k in (0..p.a.len()).filter(|&k| live(k)) {
            let mut want: Vec<usize> = Vec::new();
            for (point, w) in [(p.a[k], p.wa[k]), (p.b[k], p.wb[k])] {
                if w != 0.0 {
                    want.extend(at[point as usize].iter().filter(|&&s| s != k));
                }
            }
            want.sort_unstable();
            want.dedup();
            let (list, cuts) = p.order.slot_list(k).expect("merged lists");
            // one entry a word, ascending, so the words before and after k's own entry are the
            // springs behind and ahead of k in a forward round
            assert!(list.windows(2).all(|e| e[0].word < e[1].word), "slot {k}");
            assert_eq!(list[cuts.own as usize].word as usize, k / 64, "slot {k}");
            for (i, e) in list.iter().enumerate() {
                let mine = (cuts.own_first as usize..cuts.own_end as usize).contains(&i);
                let same = region(e.word as usize) == region(k / 64);
                assert_eq!(mine, same, "{nx}×{ny} slot {k}, entry {i}");
                elsewhere += !mine as usize;
            }
            let got: Vec<usize> = list
                .iter()
                .flat_map(|e| {
                    (0..64)
                        .filter(move |b| e.bits >> b & 1 == 1)
                        .map(move |b| e.word as usize * 64 + b)
                })
                .filter(|&s| s != k)
                .collect();
            assert_eq!(got, want, "{nx}×{ny} slot {k}");
            pinned_ends += (p.wa[k] == 0.0 || p.wb[k] == 0.0) as usize;
        }
        assert!(pinned_ends > 0, "{nx}×{ny}");
        assert_eq!(elsewhere > 0, !regions[1].is_empty(), "{nx}×{ny}");
    }
}

#[test]
fn springs_off_the_grid_pattern_are_checked_one_by_one_and_meet_the_bound() {
    let mut c = cloth(12, 10, vec![[0, 9], [11, 9]]);
    // a long spring across the cloth: no grid family, so the pass keeps the plain order
    let (a, b) = (c.index(2, 3), c.index(9, 7));
    let mut l = c.springs.to_list();
    let k = l.a.len();
    l.a.push(a as u32);
    l.b.push(b as u32);
    l.rest.push(c.pos[a].distance(c.pos[b]));
    l.kind.push(l.kind[0]);
    l.colors.push(k..k + 1);
    l.grid_order.push(k as u32);
    c.springs = crate::sim::Springs::new(c.point_count(), l, None);
    c.prev = c.pos.clone();
    shake(&mut c, 0.01, 12);
    let mut p = Provot::default();
    let r = p.run(&mut c, LIMIT);
    assert!(p.runs.is_empty(), "no runs off the grid");
    assert!(r.converged && r.fallback.is_none(), "{r:?}");
    assert!(max_excess_strain(&c, LIMIT) <= GUARANTEED_TOLERANCE);
}

#[test]
fn a_limited_pass_of_one_sweep_moves_every_point_as_one_forward_sweep_and_stops() {
    // one region, and halves and band (cut between rows), on one thread and on two
    for (nx, ny) in [(15, 11), (64, 40)] {
        for threads in [1, 2] {
            let mut c = cloth(nx, ny, vec![[0, ny - 1], [nx - 1, ny - 1], [nx / 2, 0]]);
            c.prev = c.pos.clone();
            shake(&mut c, 0.012, 5);
            let mut p = Provot::new(ProvotParams {
                sweeps: 1,
                ..ProvotParams::default()
            });
            p.refresh(&c, LIMIT);
            let case = format!("{nx}×{ny} on {threads} threads");
            let split = p.one.as_ref().expect("a single sweep on a grid").is_split();
            assert_eq!(split, nx * ny >= LIMITED_SPLIT_MIN_POINTS, "{case}");
            // stripes of whole rows, then the bands between them
            let (starts, stripes) = &p.regions;
            let parts = if split { ONE_SWEEP_STRIPES } else { 1 };
            assert_eq!((starts.len(), *stripes), (2 * parts - 1, parts), "{case}");
            // one forward Gauss–Seidel sweep over the whole order, spring by spring
            let mut reference = c.pos.clone();
            let fixes = plain_sweep(&p, &mut reference, 0..p.a.len());
            let r = crate::sim::par::with_threads(threads, || p.run(&mut c, LIMIT)).unwrap();
            assert_eq!(c.pos, reference, "{case}");
            assert_eq!(
                (r.sweeps, r.fallback, r.fixes),
                (1, None, fixes as u64),
                "{case}"
            );
            assert!(fixes > 20, "{case}: {fixes} fixes");
            // one sweep does not reach the bound here, and says so
            assert!(
                !r.converged && r.max_excess > GUARANTEED_TOLERANCE,
                "{case} {r:?}"
            );
            assert!(r.max_excess <= max_excess_strain(&c, LIMIT), "{case} {r:?}");
        }
    }
}

#[test]
fn a_limited_pass_finds_every_spring_it_left_over_the_bound_and_reports_one() {
    // a split order (halves and band) and one of one region, one to three sweeps each; a shake
    // the sweeps leave over the bound, and one so small that a sweep meets it
    for (nx, ny) in [(64, 40), (15, 11)] {
        for (sweeps, shaken) in [1, 2, 3].into_iter().flat_map(|n| [(n, 0.02), (n, 1e-4)]) {
            let mut c = cloth(nx, ny, vec![[0, ny - 1], [nx - 1, ny - 1]]);
            c.prev = c.pos.clone();
            shake(&mut c, shaken, sweeps as u64);
            let mut p = Provot::default();
            p.set_sweeps(sweeps);
            let r = p.run(&mut c, LIMIT);
            let split = match &p.one {
                Some(one) if sweeps == 1 => one.is_split(),
                _ => !p.order.regions()[1].is_empty(),
            };
            assert_eq!(split, nx * ny >= LIMITED_SPLIT_MIN_POINTS, "{nx}×{ny}");
            let mut found = Vec::new();
            p.for_each_left_over(&c.pos, |k| {
                found.push(k);
                ControlFlow::Continue(())
            });
            let over: Vec<usize> = (0..p.a.len())
                .filter(|&k| {
                    let (a, b) = (p.a[k] as usize, p.b[k] as usize);
                    c.pos[b].distance_squared(c.pos[a]) > p.tol2[k]
                })
                .collect();
            let case = format!("{nx}×{ny}, {sweeps} sweeps, shaken {shaken}");
            assert_eq!(found, over, "{case}");
            assert_eq!(r.converged, over.is_empty(), "{case} {r:?}");
            let excess: Vec<f64> = over.iter().map(|&k| p.slot_excess(&c.pos, k)).collect();
            if sweeps == 1 {
                // the single sweep's one pass reports the first it finds from its last fix on
                let reported = excess.contains(&r.max_excess);
                assert!(
                    reported || excess.is_empty() && r.max_excess == 0.0,
                    "{case}"
                );
            } else {
                // the worklist's, the first in sweep order
                assert_eq!(
                    r.max_excess,
                    excess.first().copied().unwrap_or(0.0),
                    "{case}"
                );
            }
            assert!(r.max_excess <= p.excess(&c.pos), "{case}");
            if shaken > 0.01 {
                assert!(
                    !r.converged && r.max_excess > GUARANTEED_TOLERANCE,
                    "{case} {r:?}"
                );
            }
            // the exact pass on the same cloth splits only from the larger size
            p.set_sweeps(0);
            p.refresh(&c, LIMIT);
            assert_eq!(
                p.order.regions()[1].is_empty(),
                nx * ny < SPLIT_MIN_POINTS,
                "{case}, exact"
            );
        }
    }
}

#[test]
fn changing_the_sweeps_live_gives_what_a_fresh_pass_of_that_setting_gives() {
    // a split grid: each setting has its own order (column halves, row stripes, row halves)
    let base = {
        let mut c = cloth(64, 40, vec![[0, 39], [63, 39]]);
        c.prev = c.pos.clone();
        c
    };
    let mut live = Provot::default();
    for (step, sweeps) in [1, 2, 1, 0, 1, 3].into_iter().enumerate() {
        let mut a = base.clone();
        shake(&mut a, 0.01, 40 + step as u64);
        let mut b = a.clone();
        live.set_sweeps(sweeps);
        let got = live.run(&mut a, LIMIT);
        let mut fresh = Provot::default();
        fresh.set_sweeps(sweeps);
        let want = fresh.run(&mut b, LIMIT);
        assert_eq!(a.pos, b.pos, "step {step}, {sweeps} sweeps");
        assert_eq!(got, want, "step {step}, {sweeps} sweeps");
    }
}

#[test]
fn the_cache_key_follows_every_pin_the_last_short_chunk_included() {
    // 15 × 11 = 165 points: twenty whole chunks of eight flags and five in the last
    let c = cloth(15, 11, vec![[0, 10], [14, 10]]);
    let key = super::order::CacheKey::of(&c);
    assert!(
        key == super::order::CacheKey::of(&c.clone()),
        "the same cloth, the same key"
    );
    for p in [0, 7, 8, 100, 159, 160, 164] {
        let mut moved = c.clone();
        moved.pinned[p] = !moved.pinned[p];
        assert!(super::order::CacheKey::of(&moved) != key, "pin {p} toggled");
    }
}
