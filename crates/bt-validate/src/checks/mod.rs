//! The rules, grouped by the stage of BT.CPP's loader they mirror.

pub mod conformance;
pub mod load;
pub mod strict;
pub mod structure;
pub mod tick;
