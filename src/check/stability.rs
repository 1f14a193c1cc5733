//! Naming the likely cause of a divergence: the lab's dt against the critical step the engine
//! predicts from the stiffness at rest (`sim::integrate::critical_dt`, PHYSICS.md "Beyond the
//! course").

/// One sentence on why a run likely diverged: dt against the predicted limit.
pub fn likely_cause(dt: f64, limit: f64) -> String {
    if dt > limit {
        format!(
            "dt = {} s is {:.1} × the predicted stability limit {} s (stiffness at rest): \
             raise sim.steps_per_frame or lower cloth.ks",
            crate::out::num::fmt_num(dt),
            dt / limit,
            crate::out::num::fmt_num(limit)
        )
    } else {
        format!(
            "dt = {} s is within the predicted stability limit {} s: look at collisions, \
             self-collision and external forces",
            crate::out::num::fmt_num(dt),
            crate::out::num::fmt_num(limit)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::integrate::critical_dt;
    use crate::sim::run::Run;

    #[test]
    fn the_stiff_lab_is_named_as_past_the_limit_and_the_default_as_within() {
        let lab = crate::lab::Lab::default();
        let run = Run::new(&lab);
        let limit = critical_dt(&run.cloth, &run.scene).dt;
        assert!(lab.sim.dt() < limit);
        assert!(likely_cause(lab.sim.dt(), limit).contains("is within the predicted"));

        let mut stiff = lab.clone();
        stiff.cloth.ks = 500_000.0;
        let run = Run::new(&stiff);
        let stiff_limit = critical_dt(&run.cloth, &run.scene).dt;
        assert!(
            stiff.sim.dt() > stiff_limit,
            "{} vs {stiff_limit}",
            stiff.sim.dt()
        );
        let cause = likely_cause(stiff.sim.dt(), stiff_limit);
        assert!(cause.contains("× the predicted stability limit"), "{cause}");
    }
}
