// Shared by the point-cloud targets: the readers open files by path, so the
// input is written to one per-process file on tmpfs (or the temp dir) and read.
use std::path::PathBuf;

use scanplan::scene::io::{read_cloud, ReadOptions};

fn path(ext: &str) -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    base.join(format!("scanplan-fuzz-{}.{ext}", std::process::id()))
}

/// Reads `data` as a cloud file with extension `ext`; any `Err` is fine, a panic is a finding.
pub fn read_as(ext: &str, data: &[u8]) {
    let p = path(ext);
    std::fs::write(&p, data).expect("write fuzz input");
    if let Ok(c) = read_cloud(&p, &ReadOptions::default()) {
        // A cloud that reads must be all finite (the readers promise it).
        assert!(c
            .positions_m
            .iter()
            .all(|q| q.iter().all(|v| v.is_finite())));
    }
}
