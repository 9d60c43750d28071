//! Hostile TOML into `RunConfig::parse`, then `validate` and a `--set` override built from the
//! same bytes: errors are fine, panics are not (the key locator slices the text by offsets).
#![no_main]

#[path = "../entries.rs"]
mod entries;

libfuzzer_sys::fuzz_target!(|data: &[u8]| entries::config_parse::run(data));
