//! Grounding tree object names to BDDL instances (in progress).
