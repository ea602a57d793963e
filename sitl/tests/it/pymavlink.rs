//! Whether python3 can import pymavlink, the independent MAVLink side of the interop
//! tests. Shared by this crate's integration tests and, through `#[path]`, by scanplan's
//! (`tests/it/common.rs`).
use std::process::Command;
use std::sync::OnceLock;

/// Whether pymavlink is importable, installing it if needed. Skips (loudly) only when it is
/// missing and cannot be installed.
pub fn pymavlink_available() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let has = || {
            Command::new("python3")
                .args(["-c", "import pymavlink"])
                .output()
                .is_ok_and(|o| o.status.success())
        };
        if has() {
            return true;
        }
        let _ = Command::new("python3")
            .args(["-m", "pip", "install", "--quiet", "pymavlink>=2.4.41"])
            .status();
        if has() {
            return true;
        }
        eprintln!(
            "\n!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n\
             !! SKIPPING pymavlink interop tests: python3 cannot import pymavlink and    !!\n\
             !! `python3 -m pip install pymavlink` failed.                               !!\n\
             !!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!!\n"
        );
        false
    })
}
