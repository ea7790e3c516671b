//! Behaviour-tree execution with BehaviorTree.CPP tick semantics (in progress).
