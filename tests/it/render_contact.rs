//! Colliders never show through the cloth that lies on them (issue 24): the cloth's flat
//! triangles between points resting on a surface cut into it, so a collider drawn at its true
//! size wins the depth test there. Each lab is run to rest and drawn from straight above, where
//! nothing of a collider can be in front of the cloth draped over it, with and without its
//! colliders: inside the cloth's silhouette the two pictures must agree.

use std::path::Path;

use clothlab::lab::{self, Shader, ViewSpec};
use clothlab::render::{FrameInput, Renderer};
use clothlab::sim::run::{simulate, Duration, Run};

const W: u32 = 240;
const H: u32 = 180;

/// For each shader: the pixels inside the cloth's silhouette, and how many of them show a
/// collider (the lab is run to its end once and drawn with each shader).
fn colliders_show_through_the_cloth(lab_name: &str, shaders: &[Shader]) -> Vec<(usize, usize)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("labs")
        .join(lab_name);
    let mut lab = lab::load(&path).unwrap();
    lab.view.pitch = 89.0;
    let run = simulate(&lab, Duration::Seconds(lab.sim.duration));
    let mut r = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    shaders
        .iter()
        .map(|&shader| {
            lab.view.shader = shader;
            shown_through(&mut r, &run, &lab.view)
        })
        .collect()
}

fn shown_through(r: &mut Renderer, run: &Run, view: &ViewSpec) -> (usize, usize) {
    let scene = FrameInput {
        cloth: &run.cloth,
        colliders: &run.scene.colliders,
        view,
        width: W,
        height: H,
    };
    // One camera for both pictures: the framing of the whole scene.
    let view = r.view_for(&scene);
    let with = r
        .render(&FrameInput {
            view: &view,
            ..scene
        })
        .unwrap();
    let alone = r
        .render(&FrameInput {
            view: &view,
            colliders: &[],
            ..scene
        })
        .unwrap();
    let bg = alone.get_pixel(0, 0).0;
    let cloth = |x: u32, y: u32| alone.get_pixel(x, y).0 != bg;
    let (mut inside, mut shown) = (0, 0);
    for y in 1..H - 1 {
        for x in 1..W - 1 {
            // The silhouette less its rim, where a pixel's centre may fall either side.
            let interior = cloth(x, y)
                && cloth(x - 1, y)
                && cloth(x + 1, y)
                && cloth(x, y - 1)
                && cloth(x, y + 1);
            if !interior {
                continue;
            }
            inside += 1;
            let (a, b) = (with.get_pixel(x, y).0, alone.get_pixel(x, y).0);
            if (0..3).any(|c| a[c].abs_diff(b[c]) > 2) {
                shown += 1;
            }
        }
    }
    (inside, shown)
}

/// Asserts that in `lab_name` at rest, drawn with each of `shaders`, the cloth covers more than
/// 5,000 px and no pixel inside it shows the `collider`.
fn assert_hidden(lab_name: &str, shaders: &[Shader], collider: &str) {
    let counts = colliders_show_through_the_cloth(lab_name, shaders);
    for (shader, (inside, shown)) in shaders.iter().zip(counts) {
        assert!(inside > 5_000, "{lab_name}: the cloth covers {inside} px");
        assert_eq!(
            shown, 0,
            "{shader:?}: the {collider} shows at {shown} of {inside} px"
        );
    }
}

#[test]
fn the_sphere_does_not_show_through_its_drape() {
    assert_hidden(
        "sphere.toml",
        &[Shader::Normal, Shader::BlinnPhong],
        "sphere",
    );
}

#[test]
fn the_box_and_floor_do_not_show_through_the_cloth_on_them() {
    assert_hidden("box.toml", &[Shader::Normal], "box");
}

#[test]
fn the_capsule_does_not_show_through_its_drape() {
    assert_hidden(
        "capsule.toml",
        &[Shader::Normal, Shader::BlinnPhong],
        "capsule",
    );
}
