//! Empty: Cargo takes `[build-dependencies]` into the host's feature set only for a crate with a
//! build script.

fn main() {}
