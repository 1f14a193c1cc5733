//! Without any usable adapter the renderer says which package to install. The backend is forced
//! to one this platform cannot have, in a child process of this test binary: the variable must
//! not reach the other tests, which share this process.

use std::process::Command;

use clothlab::render::{RenderError, Renderer};

/// Set in the child: run the checks instead of starting a child.
const IN_CHILD: &str = "CLOTHLAB_TEST_NO_ADAPTER_CHILD";

#[test]
fn no_adapter_names_the_package_to_install() {
    if std::env::var_os(IN_CHILD).is_none() {
        let out = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "render_no_adapter::no_adapter_names_the_package_to_install",
            ])
            .args(["--nocapture", "--test-threads=1"])
            // Metal exists only on Apple platforms, and clothlab builds wgpu without it anyway.
            .env("WGPU_BACKEND", "metal")
            .env(IN_CHILD, "1")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "the child run failed: {out:?}\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // The filter must have matched this test, or the child checked nothing.
        assert!(stdout.contains("test result: ok. 1 passed"), "{stdout}");
        return;
    }
    let err = Renderer::new().err().expect("no adapter can exist");
    assert!(matches!(err, RenderError::NoAdapter(_)), "{err:?}");
    let msg = err.to_string();
    assert!(msg.starts_with("no graphics adapter found ("), "{msg}");
    assert!(msg.contains("apt-get install mesa-vulkan-drivers"), "{msg}");
}
