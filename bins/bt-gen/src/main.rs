//! Generate a behaviour tree from an image and an instruction with a local VLM.

fn main() {}
