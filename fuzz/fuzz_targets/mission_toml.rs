#![no_main]
//! The mission file parser and validator on arbitrary text.
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use scanplan::mission::Mission;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Mission::from_toml_str(text, Path::new("fuzz.toml"), Path::new("."));
    }
});
