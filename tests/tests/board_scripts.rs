//! The board scripts' Python tests (board/test_*.py: what an emulated run's verdict says), run
//! with the workspace's tests. They need only python3 and its standard library.

use std::{path::Path, process::Command};

#[test]
fn the_board_scripts_python_tests_pass() {
    let board = Path::new(env!("CARGO_MANIFEST_DIR")).join("../board");
    let out = Command::new("python3")
        .args(["-m", "unittest", "discover", "-s"])
        .arg(&board)
        .args(["-p", "test_*.py"])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("python3 runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "board/test_*.py failed:\n{stderr}");
    // unittest reports "Ran N tests": at least the verdict tests ran.
    assert!(
        stderr.contains("Ran ") && !stderr.contains("Ran 0 tests"),
        "{stderr}"
    );
}
