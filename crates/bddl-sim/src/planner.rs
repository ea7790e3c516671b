//! A symbolic planner over the primitive action model (in progress).
