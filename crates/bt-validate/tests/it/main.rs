//! Integration tests of bt-validate: agreement with BehaviorTree.CPP 4.8.2 (through the committed
//! oracle goldens and, when `BT_ORACLE_PYTHON` is set, the live oracle), the reference data, and
//! hostile input.

mod budget;
mod groot;
mod hostile;
mod live_oracle;
mod oracle;
mod reference_data;
mod rules;
mod util;
