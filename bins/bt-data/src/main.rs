//! Build, augment, split and inspect the multimodal behaviour-tree dataset.

fn main() {}
