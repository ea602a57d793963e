//! Property tests: the readers and the mission parser return an error, never
//! panic, on arbitrary or corrupted input.

use proptest::prelude::*;
use scanplan::mission::Mission;
use scanplan::scene::io::{read_cloud, ReadOptions};

use crate::data;

fn read_bytes(ext: &str, bytes: &[u8]) -> bool {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(format!("cloud.{ext}"));
    std::fs::write(&p, bytes).unwrap();
    read_cloud(&p, &ReadOptions::default()).is_ok()
}

/// A small valid file of each format, to corrupt.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let lamp = std::fs::read(data("scenes/lamppost.pcd")).unwrap();
    let bunny = std::fs::read(data("scenes/bun_zipper.ply")).unwrap();
    let samp = std::fs::read(data("ground/samp11-utm.pcd")).unwrap();
    let autzen = std::fs::read(data("scenes/autzen_trim.laz")).unwrap();
    vec![
        ("pcd", lamp[..6000.min(lamp.len())].to_vec()),
        ("ply", bunny[..8000].to_vec()),
        ("pcd", samp[..4000].to_vec()),
        ("laz", autzen[..20_000].to_vec()),
        ("xyz", b"0 0 0\n1 2 3\n4 5 6 7 8 9\n".to_vec()),
    ]
}

proptest! {
    // 64 cases in the test suite; PROPTEST_CASES=N for a longer search.
    #![proptest_config(ProptestConfig::with_cases(std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512), ext in prop::sample::select(vec!["ply", "pcd", "las", "laz", "xyz", "csv"])) {
        let _ = read_bytes(ext, &bytes);
    }

    #[test]
    fn corrupted_files_never_panic(which in 0usize..5, flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8), cut in any::<prop::sample::Index>()) {
        let seeds = seeds();
        let (ext, mut bytes) = seeds[which].clone();
        for (at, v) in flips {
            let i = at.index(bytes.len());
            bytes[i] = v;
        }
        let keep = cut.index(bytes.len() + 1);
        bytes.truncate(keep.max(1));
        let _ = read_bytes(ext, &bytes);
    }

    #[test]
    fn arbitrary_mission_text_never_panics(text in "\\PC{0,200}") {
        let _ = Mission::from_toml_str(&text, "m.toml".as_ref(), ".".as_ref());
    }

    #[test]
    fn mission_like_text_never_panics(key in "[a-z_]{1,12}", value in prop::sample::select(vec!["1", "-1", "0", "1e309", "nan", "\"x\"", "[1, 2]", "true", "{}"]), section in prop::sample::select(vec!["scene", "scene.ground", "scene.cluster", "scene.target", "origin", "output", "scene.keep_out"])) {
        let text = format!("[{section}]\n{key} = {value}\n");
        let _ = Mission::from_toml_str(&text, "m.toml".as_ref(), ".".as_ref());
    }
}
