//! The adapters of a loaded model on its device, shared with the layers that apply them, so
//! that training can replace the matrices without rebuilding the model.

use std::collections::BTreeMap;
use std::sync::{Arc, RwLock};

use burn::tensor::Tensor;

use super::adapter::{AdapterModule, LoraAdapter};
use super::config::LoraConfig;
use super::module_path::ModulePath;
use crate::error::Result;
use crate::models::llama::to_vec;

/// One module's `A` (`[r, in]`) and `B` (`[out, r]`).
#[derive(Debug, Clone)]
pub struct LoraPair {
    /// `A`, `[r, in]`.
    pub a: Tensor<2>,
    /// `B`, `[out, r]`.
    pub b: Tensor<2>,
}

/// What a [`LoraSet`] knows of one adapted module.
#[derive(Debug, Clone, PartialEq)]
pub struct LoraModuleInfo {
    /// Naming-independent path.
    pub path: ModulePath,
    /// PEFT's name for it.
    pub peft_path: String,
    /// Rank.
    pub rank: usize,
    /// Input features.
    pub d_in: usize,
    /// Output features.
    pub d_out: usize,
    /// The update scale (`alpha / r`).
    pub scaling: f64,
}

type Shared = Arc<RwLock<Vec<LoraPair>>>;

/// Every active adapter of a model.
#[derive(Debug, Clone)]
pub struct LoraSet {
    config: LoraConfig,
    modules: Vec<LoraModuleInfo>,
    params: Shared,
}

/// A layer's handle on its adapter: `scaling · (x·Aᵀ)·Bᵀ` lands on output columns
/// `offset..offset + d_out` of the layer.
#[derive(Debug, Clone)]
pub(crate) struct LoraSlot {
    params: Shared,
    index: usize,
    scaling: f64,
    pub(crate) offset: usize,
}

impl LoraSlot {
    /// The update for `[rows, in]` inputs: `[rows, d_out]`.
    pub(crate) fn delta(&self, x: Tensor<2>) -> Tensor<2> {
        let pair = self.params.read().expect("LoRA parameters are never poisoned")[self.index].clone();
        x.matmul(pair.a.transpose()).matmul(pair.b.transpose()).mul_scalar(self.scaling)
    }
}

impl LoraSet {
    pub(crate) fn new(config: LoraConfig) -> Self {
        LoraSet { config, modules: Vec::new(), params: Arc::default() }
    }

    /// Adds a module and returns the slot its layer applies.
    pub(crate) fn push(&mut self, info: LoraModuleInfo, pair: LoraPair) -> LoraSlot {
        let index = self.modules.len();
        let slot = LoraSlot { params: self.params.clone(), index, scaling: info.scaling, offset: 0 };
        self.params.write().expect("not poisoned").push(pair);
        self.modules.push(info);
        slot
    }

    /// The hyper-parameters.
    pub fn config(&self) -> &LoraConfig {
        &self.config
    }

    /// The adapted modules, in load order (the order of [`LoraSet::params`]).
    pub fn modules(&self) -> &[LoraModuleInfo] {
        &self.modules
    }

    /// The current matrices, in module order.
    pub fn params(&self) -> Vec<LoraPair> {
        self.params.read().expect("not poisoned").clone()
    }

    /// Replaces the matrices (same order and shapes as [`LoraSet::params`]); every layer sees the
    /// new values at its next forward.
    pub fn set_params(&self, pairs: Vec<LoraPair>) {
        assert_eq!(pairs.len(), self.modules.len(), "one pair per adapted module");
        *self.params.write().expect("not poisoned") = pairs;
    }

    /// Trainable parameters in all.
    pub fn num_params(&self) -> usize {
        self.modules.iter().map(|m| m.rank * (m.d_in + m.d_out)).sum()
    }

    /// Copies the matrices to the host as a PEFT adapter.
    pub fn to_adapter(&self) -> Result<LoraAdapter> {
        let mut modules = BTreeMap::new();
        for (info, pair) in self.modules.iter().zip(self.params()) {
            let module = AdapterModule {
                peft_path: info.peft_path.clone(),
                a: to_vec(pair.a)?,
                b: to_vec(pair.b)?,
                rank: info.rank,
                d_in: info.d_in,
                d_out: info.d_out,
            };
            modules.insert(info.path.clone(), module);
        }
        Ok(LoraAdapter { config: self.config.clone(), modules })
    }
}
