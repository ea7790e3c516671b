//! The paper's offline and simulation metrics, tables and plots.
