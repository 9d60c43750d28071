//! # serocs-lcm-types
//!
//! Will hold serocs' LCM message definitions (`.lcm` files, package `serocs`) and their Rust
//! encode/decode, generated from those files at build time with lcm-gen's fingerprint algorithm.
//! Empty until the LCM telemetry issue fills it: nothing here works yet.
