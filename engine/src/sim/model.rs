//! The mass-spring model's formulas, written once: a spring's force and its elastic energy.
//! The generic force pass, RK4, implicit Euler, the statistics and the grid kernel's portable
//! loops call these; the kernel's vector loops are these formulas in lanes, each saying in one
//! line where it rounds otherwise.

/// l, 1/l and 1/l² of a spring from l² (∞ and NaN when l² is 0: see [`spring_scale`]): 1/l² is
/// divided while the root is taken and 1/l = l · 1/l², so the divider's two operations can run
/// side by side instead of one after the other.
#[inline(always)]
pub fn lengths(l2: f64) -> (f64, f64, f64) {
    let l = l2.sqrt();
    let inv_l2 = 1.0 / l2;
    (l, l * inv_l2, inv_l2)
}

/// d · Δv, the damping's projection of the ends' relative velocity on d = x_b − x_a, fused:
/// dx·du, then + dy·dv, then + dz·dw.
#[inline(always)]
pub fn damping_dot(d: [f64; 3], dv: [f64; 3]) -> f64 {
    d[2].mul_add(dv[2], d[1].mul_add(dv[1], d[0] * dv[0]))
}

/// The scale s of a spring's force on its `a` end, F_a = s · d with d = x_b − x_a and l² = |d|²:
/// Hooke's k (l − rest) plus the damping kd (d · Δv) / l, along d / l (PHYSICS.md), written
/// k (l − rest) / l undamped and (k (l − rest) · l + kd (d · Δv)) / l² damped (one fused
/// multiply-add, no 1/l). `dot` is [`damping_dot`], read only when `DAMPED`.
///
/// 0 where the scale is NaN: on a finite state that is exactly where a spring must give no
/// force, a kernel slot with no live spring (its rest length is NaN) and a spring whose ends
/// coincide (l = 0: the numerator is 0, times 1/l² = ∞). A state past divergence (non-finite
/// positions, or ends 1e154 m apart) gets no spring force rather than NaN; the stepper reports it
/// from the positions all the same.
#[inline(always)]
pub fn spring_scale<const DAMPED: bool>(l2: f64, rest: f64, k: f64, kd: f64, dot: f64) -> f64 {
    let (l, inv_l, inv_l2) = lengths(l2);
    let s = if DAMPED {
        (k * (l - rest)).mul_add(l, kd * dot) * inv_l2
    } else {
        k * (l - rest) * inv_l
    };
    if s.is_nan() {
        0.0
    } else {
        s
    }
}

/// A spring's elastic energy, ½ k (l − rest)² (J), from its stretch l − rest.
#[inline(always)]
pub fn spring_energy(k: f64, stretch: f64) -> f64 {
    0.5 * (k * stretch * stretch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_is_hookes_law_with_damping_along_the_spring() {
        // a spring of rest 1 stretched to 2 along x, its b end moving away at 3 m/s
        let (k, kd) = (10.0, 0.5);
        let d = [2.0, 0.0, 0.0];
        let dot = damping_dot(d, [3.0, 0.0, 0.0]);
        let s = spring_scale::<true>(4.0, 1.0, k, kd, dot);
        // F_a = (k (l − rest) + kd (d̂ · Δv)) d̂ = (10 + 1.5) x̂, and d · s = 2 s
        assert_eq!(2.0 * s, 11.5);
        assert_eq!(2.0 * spring_scale::<false>(4.0, 1.0, k, kd, f64::NAN), 10.0);
        assert_eq!(spring_energy(k, 1.0), 5.0);
    }

    #[test]
    fn coincident_ends_and_dead_slots_give_no_force() {
        assert_eq!(spring_scale::<true>(0.0, 1.0, 10.0, 0.5, 0.0), 0.0);
        assert_eq!(spring_scale::<false>(0.0, 1.0, 10.0, 0.0, 0.0), 0.0);
        assert_eq!(spring_scale::<false>(4.0, f64::NAN, 10.0, 0.0, 0.0), 0.0);
        // at rest exactly: no force, not an ulp of one
        assert_eq!(spring_scale::<true>(2.0, 2f64.sqrt(), 10.0, 0.5, 0.0), 0.0);
    }
}
