//! The simulator's flags: which rules an episode runs under and with which tick semantics.

use bddl_sim::benchmark::RuleSet;
use bddl_sim::episode::ExecMode;

/// Which rule set (`--rules`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RulesArg {
    /// The calibrated OmniGibson rules with the task's overrides.
    Omnigibson,
    /// Physically plausible rules.
    Strict,
}

impl RulesArg {
    /// The suite's rule set.
    pub fn rule_set(self) -> RuleSet {
        match self {
            RulesArg::Omnigibson => RuleSet::Omnigibson,
            RulesArg::Strict => RuleSet::Strict,
        }
    }
}

/// Which tick semantics (`--mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// The authors' Python executor (the scoring reference).
    Reference,
    /// BehaviorTree.CPP 4's builtin nodes.
    Btcpp,
}

impl ModeArg {
    /// The executor's mode.
    pub fn exec_mode(self) -> ExecMode {
        match self {
            ModeArg::Reference => ExecMode::Reference,
            ModeArg::Btcpp => ExecMode::BtCpp,
        }
    }
}
