//! Score predictions: offline structural metrics, simulation success, the benchmark table.

fn main() {}
