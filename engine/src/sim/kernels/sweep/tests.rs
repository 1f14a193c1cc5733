//! Tests of `sweep`: odd orders, the checks `SweepOrder::new` makes, and thread-count independence.

use super::*;

const EMPTY: Slot = Slot {
    a: 0,
    b: 0,
    wa: 0.0,
    wb: 0.0,
    constrained: false,
};

fn spring(a: u32, b: u32) -> Slot {
    Slot {
        a,
        b,
        wa: 0.5,
        wb: 0.5,
        constrained: true,
    }
}

const PARAMS: SweepParams = SweepParams {
    over_relax: 1.5,
    max_sweeps: 2000,
    whole_sweeps: false,
};

/// Every slot's bound at `rest` × 1.1 and its target at `rest`.
fn bounded(mut order: SweepOrder, slots: usize, rest: f64) -> SweepOrder {
    order.set_bounds(
        &vec![(1.1 * rest) * (1.1 * rest); slots],
        &vec![rest; slots],
    );
    order
}

fn all_queued(order: &SweepOrder) -> Vec<u64> {
    vec![u64::MAX; order.words()]
}

#[test]
fn an_empty_order_sweeps_nothing() {
    let mut order = SweepOrder::new(0, &[], [0, 0], usize::MAX);
    assert_eq!(order.words(), 0);
    let r = order.sweep(&mut [], &mut [], PARAMS);
    assert_eq!((r.sweeps, r.fixes, r.converged), (0, 0, true));
}

#[test]
fn a_single_spring_is_shortened_to_its_target_once_over_relaxed() {
    let mut order = bounded(
        SweepOrder::new(2, &[spring(1, 0)], [1, 1], usize::MAX),
        1,
        1.0,
    );
    let mut pos = [DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0)];
    let mut queue = all_queued(&order);
    let r = order.sweep(&mut pos, &mut queue, PARAMS);
    // length 2 → each end moves 1.5 · (2 − 1) / 2 inwards: 0.5 apart, within the bound
    assert_eq!(
        pos,
        [DVec3::new(0.75, 0.0, 0.0), DVec3::new(1.25, 0.0, 0.0)]
    );
    assert_eq!((r.fixes, r.converged), (1, true));
    assert_eq!(queue, vec![0], "a converged sweep empties the queue");
}

#[test]
fn pins_everywhere_leave_every_point_where_it_is() {
    // every slot empty (both ends pinned), every bit queued: nothing is read or moved
    let slots = vec![EMPTY; 70];
    let mut order = bounded(SweepOrder::new(3, &slots, [70, 70], usize::MAX), 70, 1.0);
    let mut pos = [DVec3::ZERO, DVec3::X * 5.0, DVec3::Y * 9.0];
    let before = pos;
    let r = order.sweep(&mut pos, &mut all_queued(&order), PARAMS);
    assert_eq!(pos, before);
    assert_eq!((r.fixes, r.checks, r.converged), (0, 0, true));
}

#[test]
fn a_pinned_end_does_not_move() {
    let s = Slot {
        wa: 0.0,
        wb: 1.0,
        ..spring(0, 1)
    };
    let mut order = bounded(SweepOrder::new(2, &[s], [1, 1], usize::MAX), 1, 1.0);
    let mut pos = [DVec3::ZERO, DVec3::new(0.0, -3.0, 0.0)];
    order.sweep(&mut pos, &mut all_queued(&order), PARAMS);
    assert_eq!(pos[0], DVec3::ZERO);
    assert!(pos[1].length() <= 1.1 * (1.0 + 1e-12), "{:?}", pos[1]);
}

/// Two chains of 40 points (left: points 0..40, right 40..80) and springs joining them (the
/// band), as a split order: each region starts on a word.
fn split_order() -> (Vec<Slot>, [usize; 2]) {
    let mut slots: Vec<Slot> = (1..40).map(|i| spring(i, i - 1)).collect();
    slots.resize(64, EMPTY);
    slots.extend((41..80).map(|i| spring(i, i - 1)));
    slots.resize(128, EMPTY);
    slots.extend((0..40).step_by(3).map(|i| spring(i + 40, i)));
    (slots, [64, 128])
}

fn zigzag(n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|p| {
            let t = p as f64;
            DVec3::new(t * 1.4, (t * 0.7).sin() * 0.6, (p % 40) as f64 * 0.2)
        })
        .collect()
}

#[test]
fn one_and_two_threads_give_the_same_bits_on_a_split_order() {
    let (slots, starts) = split_order();
    let run = |threads: usize| {
        crate::sim::par::with_threads(threads, || {
            let mut order = bounded(SweepOrder::new(80, &slots, starts, 0), slots.len(), 1.0);
            let mut pos = zigzag(80);
            let r = order.sweep(&mut pos, &mut all_queued(&order), PARAMS);
            (pos, r)
        })
        .unwrap()
    };
    let ((one, r1), (two, r2)) = (run(1), run(2));
    assert!(r1.converged && r1.fixes > 50 && r1.sweeps > 2, "{r1:?}");
    assert_eq!(r1, r2);
    let bits = |p: &[DVec3]| {
        p.iter()
            .map(|v| v.to_array().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&one), bits(&two));
    for s in slots.iter().filter(|s| s.constrained) {
        let l = one[s.a as usize].distance(one[s.b as usize]);
        assert!(l <= 1.1 * (1.0 + 1e-12), "{l}");
    }
}

#[test]
fn whole_sweeps_stop_after_the_budget_with_the_band_swept_once() {
    let (slots, starts) = split_order();
    let mut order = bounded(SweepOrder::new(80, &slots, starts, 0), slots.len(), 1.0);
    let mut pos = zigzag(80);
    let p = SweepParams {
        max_sweeps: 1,
        whole_sweeps: true,
        ..PARAMS
    };
    let r = order.sweep(&mut pos, &mut all_queued(&order), p);
    assert_eq!(r.sweeps, 1);
    assert!(!r.converged);
    // every band spring was checked once: a check of each region's queued slots, no more
    let constrained = slots.iter().filter(|s| s.constrained).count() as u64;
    assert!(
        r.checks >= constrained && r.checks < 2 * constrained,
        "{r:?}"
    );
}

#[test]
#[should_panic(expected = "point 39 is an end of springs of both halves")]
fn halves_sharing_a_point_are_refused() {
    let (mut slots, starts) = split_order();
    slots[64] = spring(40, 39);
    SweepOrder::new(80, &slots, starts, 0);
}

#[test]
#[should_panic(expected = "slot 0 names a point past the cloth's 2")]
fn an_end_past_the_cloth_is_refused() {
    SweepOrder::new(2, &[spring(2, 0)], [1, 1], usize::MAX);
}

#[test]
#[should_panic(expected = "the positions of the order's cloth")]
fn positions_of_another_cloth_are_refused() {
    let mut order = SweepOrder::new(2, &[spring(1, 0)], [1, 1], usize::MAX);
    order.sweep(&mut [DVec3::ZERO], &mut [1], PARAMS);
}

#[test]
#[should_panic(expected = "the regions start on words, in order")]
fn regions_off_word_boundaries_are_refused() {
    let (slots, _) = split_order();
    SweepOrder::new(80, &slots, [60, 128], 0);
}
