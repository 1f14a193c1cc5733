//! Once warm, a step of the implicit and position-based methods allocates nothing: every buffer
//! lives in `integrate::Scratch` and is only resized. Counted by a global allocator wrapper, on a
//! one-thread pool, per thread: the other tests of this binary allocate on their own threads
//! meanwhile, and the pool's one worker runs all of a step.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use clothlab::lab::{parse_toml, Integrator};
use clothlab::sim::integrate::{self, ForceScratch, Scratch};
use clothlab::sim::run::Run;

struct Counting;

thread_local! {
    // Const-initialised and without Drop, so reading it never allocates (it runs inside alloc).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    // try_with: a thread being torn down may still allocate after its locals are gone.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

/// Allocations made so far on the calling thread.
fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn warm_steps_allocate_nothing() {
    let lab = parse_toml(
        "[cloth]\nnx = 8\nny = 8\nspring_damping = 0.01\n[sim]\nprovot = false\nsubsteps = 3\niterations = 4\n",
        "alloc.toml",
    )
    .unwrap();
    clothlab::sim::par::with_threads(1, || {
        for method in [
            Integrator::ImplicitEuler,
            Integrator::Xpbd,
            Integrator::Vbd,
            Integrator::Rk4,
        ] {
            let mut run = Run::new(&lab);
            run.scene.integrator = method;
            let mut scratch = Scratch::default();
            let mut forces = ForceScratch::default();
            let mut force = Vec::new();
            let mut t = 0.0;
            let mut step = |run: &mut Run| {
                integrate::forces_at(&run.cloth, &run.scene, t, true, &mut forces, &mut force);
                integrate::advance(&mut run.cloth, &run.scene, &force, t, &mut scratch);
                t += run.scene.dt;
            };
            for _ in 0..3 {
                step(&mut run);
            }
            let before = allocations();
            for _ in 0..5 {
                step(&mut run);
            }
            let during = allocations() - before;
            assert_eq!(
                during,
                0,
                "{}: {during} allocations in 5 warm steps",
                method.name()
            );
            assert!(run.cloth.pos.iter().all(|p| p.is_finite()));
        }
    })
    .unwrap();
}
