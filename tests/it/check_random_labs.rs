//! Random valid labs (small grids, random spring families, pins, colliders, self-collision, wind,
//! tearing, integrators) run a few steps without a panic, and their expectations judge cleanly.

use proptest::prelude::*;

fn lab_text() -> impl Strategy<Value = String> {
    (
        (2usize..7, 2usize..7, any::<bool>(), any::<[bool; 3]>(), 0usize..3),
        (any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>()),
        (0usize..3, 1u32..40, 100.0f64..50_000.0),
        proptest::collection::vec((0u8..3, -1.0f64..2.0, 0.05f64..0.6, 0.0f64..1.0), 0..3),
    )
        .prop_map(|((nx, ny, horizontal, [st, sh, be], pins), (euler, provot, selfc, wind, tear), (_, spf, ks), colliders)| {
            let pinned = match pins {
                0 => "[]".to_string(),
                1 => format!("[[0, {}]]", ny - 1),
                _ => format!("[[0, {}], [{}, {}]]", ny - 1, nx - 1, ny - 1),
            };
            let mut t = format!(
                "[cloth]\nnx = {nx}\nny = {ny}\norientation = \"{}\"\npinned = {pinned}\nks = {ks}\n\
                 structural = {st}\nshearing = {sh}\nbending = {be}\n\n\
                 [sim]\nsteps_per_frame = {spf}\nintegrator = \"{}\"\nprovot = {provot}\n\n\
                 [self_collision]\nenabled = {selfc}\n\n[wind]\nenabled = {wind}\n\n[tear]\nenabled = {tear}\n",
                if horizontal { "horizontal" } else { "vertical" },
                if euler { "symplectic_euler" } else { "verlet" },
            );
            for (kind, y, size, friction) in colliders {
                t += &match kind {
                    0 => format!("\n[[sphere]]\norigin = [0.5, {y}, 0.5]\nradius = {size}\nfriction = {friction}\n"),
                    1 => format!("\n[[plane]]\npoint = [0.0, {y}, 0.0]\nnormal = [0.1, 1.0, 0.0]\nfriction = {friction}\n"),
                    _ => format!("\n[[box]]\ncenter = [0.5, {y}, 0.5]\nhalf_extents = [{size}, {size}, {size}]\nrotation = [10.0, 20.0, 0.0]\nfriction = {friction}\n"),
                };
            }
            t += &format!(
                "\n[[check]]\nat = 0.005\nexpect = \"not diverged\"\n\n[[check]]\nat = 0.01\nexpect = \"point[{},{}].y < 10\"\n\n[[check]]\nat = 0.01\nexpect = \"points_inside >= 0\"\n",
                nx - 1,
                ny - 1
            );
            t
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn random_valid_labs_step_and_judge_without_panic(text in lab_text()) {
        let lab = clothlab::lab::parse_toml(&text, "random.toml").expect("generated labs are valid");
        let checks = clothlab::check::parse_checks(&lab).expect("generated checks parse");
        let (outcomes, run) = clothlab::check::run::run_checks(&lab, &checks).expect("within limits");
        prop_assert_eq!(outcomes.len(), 3);
        prop_assert!(run.steps >= 1);
        // a point's y is finite, so `< 10` judges it (or the run diverged and says so)
        for o in &outcomes {
            prop_assert!(!o.measured.is_empty());
            prop_assert!(o.measured != "NaN", "{:?}", o);
        }
    }
}
