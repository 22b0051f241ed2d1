//! A build without the `viewer` feature (the default) still has `polypack view`, and it says how
//! to build with the feature instead of failing obscurely.
#![cfg(not(feature = "viewer"))]

use std::process::Command;

#[test]
fn view_says_how_to_build_the_viewer() {
    let golden = concat!(env!("CARGO_MANIFEST_DIR"), "/recordings/small_biaxial.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_polypack"))
        .args(["view", golden, "--save", "never-written.rrd"])
        .output()
        .expect("the polypack binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("built without the Rerun viewer"),
        "{stderr}"
    );
    assert!(stderr.contains("--features viewer"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!std::path::Path::new("never-written.rrd").exists());
}
