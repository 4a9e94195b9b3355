//! End-to-end tests of standoff: they run the real binaries as processes
//! (see `tests/tests/*.rs`). This library holds shared helpers.

use std::path::PathBuf;

/// Path of a workspace binary built by cargo for these tests.
pub fn binary(name: &str) -> PathBuf {
    let mut dir = std::env::current_exe().unwrap_or_default();
    dir.pop();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir.join(name)
}
