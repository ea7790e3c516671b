//! The 22 primitives: preconditions and effects on the symbolic world (in progress).
