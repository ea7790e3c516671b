//! RLDS episodes to frames, teacher calls, augmentation and two-turn training records.
