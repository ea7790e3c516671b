//! Wire formats of reports. Human-readable rendering lives in the `bt-lint` binary.

pub mod json;
