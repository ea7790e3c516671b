//! The 15-task BEHAVIOR-1K benchmark suite, loaded from data (in progress).
