#![no_main]
//! The native TOML parser must never panic, whatever the bytes.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(src) = std::str::from_utf8(data) {
        if let Ok(tree) = taems::format::parse_toml("fuzz.toml", src) {
            let again = taems::format::parse_toml("fuzz.toml", &taems::format::to_toml(&tree));
            assert!(again.is_ok(), "{again:?}");
        }
    }
});
