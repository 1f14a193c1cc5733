//! Without any usable adapter the renderer says which package to install. The backend is forced
//! to one this platform cannot have, in this test's own process.

use clothlab::render::{RenderError, Renderer};

#[test]
fn no_adapter_names_the_package_to_install() {
    // Metal exists only on Apple platforms, and clothlab builds wgpu without it anyway.
    std::env::set_var("WGPU_BACKEND", "metal");
    let err = Renderer::new().err().expect("no adapter can exist");
    assert!(matches!(err, RenderError::NoAdapter(_)), "{err:?}");
    let msg = err.to_string();
    assert!(msg.starts_with("no graphics adapter found ("), "{msg}");
    assert!(msg.contains("apt-get install mesa-vulkan-drivers"), "{msg}");
}
