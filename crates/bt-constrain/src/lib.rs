//! Grammar-constrained decoding for behaviour-tree generation.
