//! The headless run loop shared by `clothlab run`, checks, sweeps and the TUI's simulation thread:
//! step until a count is reached, the run diverges, or the caller says stop.

use std::ops::ControlFlow;

use crate::lab::Lab;
use crate::sim::build::build_cloth;
use crate::sim::{Cloth, Scene, Stats, Stepper};

/// How long to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Duration {
    Seconds(f64),
    Steps(u64),
}

impl Duration {
    /// The number of steps of `dt` it takes (seconds round to the nearest step).
    pub fn steps(self, dt: f64) -> u64 {
        match self {
            Duration::Steps(n) => n,
            Duration::Seconds(s) => (s / dt).round().max(0.0) as u64,
        }
    }
}

/// A cloth, its scene, a stepper and its statistics: everything one run needs.
pub struct Run {
    pub cloth: Cloth,
    pub scene: Scene,
    pub stepper: Stepper,
    pub stats: Stats,
}

impl Run {
    pub fn new(lab: &Lab) -> Run {
        let cloth = build_cloth(lab);
        let scene = Scene::from_lab(lab);
        let mut run = Run {
            cloth,
            scene,
            stepper: Stepper::new(),
            stats: Stats::default(),
        };
        run.stepper.publish(&run.cloth, &run.scene, &mut run.stats);
        run
    }

    /// Runs `steps` more steps, calling `on_frame` after every frame (steps_per_frame steps, when
    /// the whole-cloth stats are fresh); stops early on divergence or when `on_frame` breaks.
    /// The stats are fresh on return.
    pub fn run_for(
        &mut self,
        steps: u64,
        mut on_frame: impl FnMut(&Cloth, &Stats) -> ControlFlow<()>,
    ) {
        let spf = self.scene.steps_per_frame.max(1) as u64;
        {
            for _ in 0..steps {
                self.stepper
                    .step(&mut self.cloth, &self.scene, &mut self.stats);
                if self.stats.diverged.is_some() {
                    break;
                }
                if self.stats.steps.is_multiple_of(spf)
                    && on_frame(&self.cloth, &self.stats).is_break()
                {
                    break;
                }
            }
        }
        self.stepper
            .publish(&self.cloth, &self.scene, &mut self.stats);
    }
}

/// Builds the lab's cloth and runs it for `duration` (convenience for tests and scripts).
pub fn simulate(lab: &Lab, duration: Duration) -> Run {
    let mut run = Run::new(lab);
    let steps = duration.steps(run.scene.dt);
    run.run_for(steps, |_, _| ControlFlow::Continue(()));
    run
}
