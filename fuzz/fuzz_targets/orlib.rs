#![no_main]
//! The OR-Library set-cover reader on arbitrary text (both cost modes).
use libfuzzer_sys::fuzz_target;
use scanplan::cover::orlib::{parse, Costs};

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = parse(text, "fuzz.txt", Costs::Weighted);
        let _ = parse(text, "fuzz.txt", Costs::Unicost);
    }
});
