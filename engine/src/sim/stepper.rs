//! The step pipeline: forces → integrate → self-collision → colliders → tear → Provot, with
//! reusable scratch buffers so no step allocates once warm.
//!
//! Only the stages the scene has run: no hash without self-collision, no collider pass without
//! colliders, no wind pass without wind, no tear check without tearing.

use std::time::Instant;

use glam::DVec3;

use crate::lab::ProvotVelocity;
use crate::sim::collide::{self, self_collision, NearList};
use crate::sim::kernels::vector::{coords, coords_mut, scaled_difference};
use crate::sim::scene::ProvotScene;
use crate::sim::stats::{self, EnergyBudget};
use crate::sim::wind::WindShares;
use crate::sim::{constraints, forces, integrate, tear, Cloth, Divergence, Scene, Stats};

/// Owns only scratch buffers; all state comes in as arguments, so one stepper can run many cloths.
#[derive(Default)]
pub struct Stepper {
    force: Vec<DVec3>,
    kernel: forces::ForceKernel,
    wind: WindShares,
    /// positions right after integration (symplectic Euler turns later corrections into velocity)
    integrated: Vec<DVec3>,
    /// the Provot pass: its tunables and cached springs
    pub provot: constraints::Provot,
    /// positions before the Provot pass, when its corrections keep the velocity
    before_provot: Vec<DVec3>,
    /// positions and time at the latest publish, for the frame's kinetic energy
    frame_start: Vec<DVec3>,
    frame_start_s: f64,
    /// self-collision's pairs (a Verlet list over the spatial hash)
    near: NearList,
    pushes: self_collision::Pushes,
    /// the integrators' own buffers and tunables (`integrate::Scratch`)
    pub method: integrate::Scratch,
}

impl Stepper {
    pub fn new() -> Self {
        Stepper::default()
    }

    /// Advances `cloth` by one `scene.dt` and updates `stats` for that step. Does nothing once
    /// `stats.diverged` is set.
    pub fn step(&mut self, cloth: &mut Cloth, scene: &Scene, stats: &mut Stats) {
        if stats.diverged.is_some() {
            return;
        }
        if stats.steps == 0 {
            stats::measure_with(cloth, scene, stats, self.kernel.layout());
            stats.budget = EnergyBudget::at_start(cloth, scene, stats);
            self.frame_start.clone_from(&cloth.pos);
            self.frame_start_s = stats.sim_time_s;
        }
        let n = cloth.point_count();
        let started = Instant::now();

        // 1. forces
        // one clock read a stage: the step's start is the first stage's, its end the last's
        let mut t = started;
        self.force.resize(n, DVec3::ZERO);
        let wind = scene
            .wind
            .and_then(|strength| self.wind.at(cloth, stats.sim_time_s, strength));
        // symplectic Euler and Verlet integrate each point right after its force sum (their time
        // counts as forces); the other methods take the force buffer
        let fused = forces::forces_and_integrate(cloth, scene, wind, &mut self.kernel);
        if !fused {
            forces::total_forces_with(cloth, scene, wind, &mut self.kernel, &mut self.force);
        }
        stats.stage.forces += lap(&mut t);

        // 2. integrate
        if !fused {
            integrate::advance(
                cloth,
                scene,
                &self.force,
                stats.sim_time_s,
                &mut self.method,
            );
        }
        let velocity_state = integrate::has_velocity_state(scene.integrator);
        let corrects =
            scene.self_collision.is_some() || !scene.colliders.is_empty() || scene.provot.is_some();
        if velocity_state && corrects {
            self.integrated.clear();
            self.integrated.extend_from_slice(&cloth.pos);
        }
        stats.stage.integrate += lap(&mut t);

        // 3. self-collision
        if let Some(thickness) = scene.self_collision {
            self_collision::find_pairs(cloth, &mut self.near, thickness);
            stats.stage.hash += lap(&mut t);
            let pairs = self_collision::compute_pushes(cloth, &self.near, &mut self.pushes);
            self_collision::apply_pushes(cloth, &self.pushes, scene.steps_per_frame);
            stats.self_collision_pairs = pairs;
            stats.self_collision_pairs_peak = stats.self_collision_pairs_peak.max(pairs);
            stats.stage.self_collide += lap(&mut t);
        }

        // 4. colliders
        if !scene.colliders.is_empty() {
            collide::collide_all(cloth, &scene.colliders);
            stats.stage.collide += lap(&mut t);
        }

        // 5. tearing, before Provot so a torn spring is not first pulled back
        if let Some(threshold) = scene.tear {
            tear::tear(cloth, threshold, stats.steps + 1, stats);
            stats.stage.tear += lap(&mut t);
        }

        // 6. Provot
        if let Some(provot) = scene.provot {
            self.provot_stage(cloth, provot, velocity_state, stats);
            stats.stage.constraints += lap(&mut t);
        }

        // velocities after the corrections
        self.velocities(cloth, scene.dt, velocity_state, corrects);
        stats.stage.integrate += lap(&mut t);

        stats.steps += 1;
        stats.sim_time_s = stats.steps as f64 * scene.dt;
        let seconds = t.duration_since(started).as_secs_f64();
        stats.wall_time_s += seconds;
        if stats
            .steps
            .is_multiple_of(scene.steps_per_frame.max(1) as u64)
        {
            self.publish(cloth, scene, stats);
        }
    }

    /// The Provot pass of `provot` on `cloth`, its report into `stats`; with `keep`, the
    /// correction moved with the state the next step's velocity comes from.
    fn provot_stage(
        &mut self,
        cloth: &mut Cloth,
        provot: ProvotScene,
        velocity_state: bool,
        stats: &mut Stats,
    ) {
        let keep = provot.velocity == ProvotVelocity::Keep;
        if keep {
            self.before_provot.clone_from(&cloth.pos);
        }
        if self.provot.params.sweeps != provot.sweeps {
            self.provot.set_sweeps(provot.sweeps);
        }
        let r = self.provot.run(cloth, provot.limit);
        if keep {
            // the correction moves the state the next step's velocity comes from with it
            let base = if velocity_state {
                &mut self.integrated
            } else {
                &mut cloth.prev
            };
            for ((b, &p), &q) in base.iter_mut().zip(&cloth.pos).zip(&self.before_provot) {
                *b += p - q;
            }
        }
        stats.provot_sweeps = r.sweeps;
        stats.provot_sweeps_max = stats.provot_sweeps_max.max(r.sweeps);
        stats.provot_sweeps_total += r.sweeps as u64;
        stats.provot_spring_checks_total += r.spring_checks;
        stats.provot_fixes_total += r.fixes;
        if let Some(t) = r.fallback {
            stats.provot_fallbacks += 1;
            stats.provot_fallback_t_min = Some(stats.provot_fallback_t_min.map_or(t, |m| m.min(t)));
        }
        if !r.converged {
            stats.provot_cap_hits += 1;
        }
    }

    /// The velocities after the step's corrections: a method with velocity state adds what the
    /// corrections moved (over dt) to its own; Verlet's are (x − x_prev) / dt.
    fn velocities(&self, cloth: &mut Cloth, dt: f64, velocity_state: bool, corrects: bool) {
        let inv_dt = 1.0 / dt;
        if velocity_state {
            if corrects {
                for k in 0..cloth.point_count() {
                    let moved = cloth.pos[k] - self.integrated[k];
                    if moved != DVec3::ZERO {
                        cloth.vel[k] += moved * inv_dt;
                    }
                }
            }
        } else {
            let out = coords_mut(&mut cloth.vel);
            scaled_difference(coords(&cloth.pos), coords(&cloth.prev), inv_dt, out);
        }
    }

    /// Refreshes the whole-cloth measures of `stats` and checks for divergence (done every frame by
    /// `step`; call it at any other publish point).
    pub fn publish(&mut self, cloth: &Cloth, scene: &Scene, stats: &mut Stats) {
        stats::measure_with(cloth, scene, stats, self.kernel.layout());
        let interval = stats.sim_time_s - self.frame_start_s;
        if self.frame_start.len() == cloth.pos.len() && interval > 0.0 {
            stats.kinetic_energy_frame = stats::frame_kinetic_energy(
                &self.frame_start,
                &cloth.pos,
                scene.point_mass,
                interval,
            );
        }
        if interval != 0.0 || self.frame_start.len() != cloth.pos.len() {
            self.frame_start.clone_from(&cloth.pos);
            self.frame_start_s = stats.sim_time_s;
        }
        if stats.diverged.is_none() && stats.steps > 0 {
            if let Some(reason) = stats::divergence(cloth, stats) {
                stats.diverged = Some(Divergence {
                    step: stats.steps,
                    time_s: stats.sim_time_s,
                    reason,
                });
            }
        }
    }
}

/// Seconds since `t`, restarting it.
fn lap(t: &mut Instant) -> f64 {
    let now = Instant::now();
    let s = now.duration_since(*t).as_secs_f64();
    *t = now;
    s
}
