//! Output into a pipe whose reader has gone (`fringe bench | head -1`) ends the process quietly.

use std::process::{Command, Stdio};

#[cfg(unix)]
#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fringe"))
        .args(["bench", "--filter", "memory-floor", "--size", "256x256", "--repeat", "50"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs fringe");
    // Close the reading end before the results are printed.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("waits");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    assert!(!out.status.success(), "a write to the closed pipe must end the run");
}
