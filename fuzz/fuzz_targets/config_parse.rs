//! Hostile TOML into `RunConfig::parse`, then `validate` and a `--set` override built from the
//! same bytes: errors are fine, panics are not (the key locator slices the text by offsets).
#![no_main]

use libfuzzer_sys::fuzz_target;
use serocs_bridge::config::RunConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(config) = RunConfig::parse(text, "fuzz.toml") {
        let _ = config.validate();
    }
    let mut config = RunConfig::default();
    if let Some((k, v)) = text.split_once('=') {
        let _ = config.apply_override(k, v);
        let _ = config.validate();
    }
});
