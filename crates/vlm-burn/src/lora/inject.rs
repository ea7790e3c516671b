//! Giving layers their adapters while a model loads, the way PEFT injects them: each linear
//! layer asks by its checkpoint name; the plan answers with an adapter slot, a delta to merge
//! into the weight, or nothing.

use std::collections::BTreeSet;
use std::sync::Mutex;

use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::adapter::{AdapterModule, LoraAdapter};
use super::config::LoraConfig;
use super::module_path::{ModulePath, PeftRoots};
use super::params::{LoraModuleInfo, LoraPair, LoraSet, LoraSlot};
use crate::error::{Result, VlmError};

/// Where a model's adapters come from.
#[derive(Debug, Clone)]
pub enum LoraSource {
    /// A PEFT adapter read from disk.
    Adapter(LoraAdapter),
    /// New adapters for training, initialised as PEFT does (`A` Kaiming-uniform, `B = 0`).
    Fresh {
        /// Rank, scale and targets.
        config: LoraConfig,
        /// Seed of `A`'s initialisation.
        seed: u64,
    },
}

/// How adapters are applied to a model being loaded.
#[derive(Debug, Clone)]
pub struct LoraPlan {
    /// The adapters.
    pub source: LoraSource,
    /// Fold `scaling · B·A` into the base weights instead of keeping the adapters apart.
    pub merge: bool,
    /// The family's module tree, for naming fresh adapters.
    pub roots: PeftRoots,
}

/// What one layer gets.
pub(crate) enum LayerLora {
    /// No adapter.
    None,
    /// Add this `[out, in]` matrix to the weight.
    Merge(Vec<f32>),
    /// Apply this adapter beside the weight.
    Slot(LoraSlot),
}

struct Building {
    set: LoraSet,
    used: BTreeSet<ModulePath>,
    rng: ChaCha8Rng,
}

/// The plan while the model loads.
pub(crate) struct LoraInjector {
    plan: LoraPlan,
    device: Device,
    building: Mutex<Building>,
}

impl LoraInjector {
    pub(crate) fn new(plan: LoraPlan, device: Device) -> Self {
        let (config, seed) = match &plan.source {
            LoraSource::Adapter(a) => (a.config.clone(), 0),
            LoraSource::Fresh { config, seed } => (config.clone(), *seed),
        };
        let building =
            Building { set: LoraSet::new(config), used: BTreeSet::new(), rng: ChaCha8Rng::seed_from_u64(seed) };
        LoraInjector { plan, device, building: Mutex::new(building) }
    }

    /// The adapter of the layer stored as `prefix` (`{prefix}.weight`), `[out, in]`.
    pub(crate) fn for_layer(&self, prefix: &str, d_in: usize, d_out: usize) -> Result<LayerLora> {
        let path = ModulePath::of(prefix);
        let mut b = self.building.lock().expect("not poisoned");
        let module = match &self.plan.source {
            LoraSource::Adapter(adapter) => match adapter.modules.get(&path) {
                Some(m) => m.clone(),
                None => return Ok(LayerLora::None),
            },
            LoraSource::Fresh { config, .. } => {
                if !config.targets(prefix) {
                    return Ok(LayerLora::None);
                }
                let rank = config.rank_for(prefix);
                let bound = 1.0 / (d_in as f32).sqrt();
                let a = (0..rank * d_in).map(|_| b.rng.random_range(-bound..bound)).collect();
                let peft_path = self.plan.roots.peft_path(&path);
                AdapterModule { peft_path, a, b: vec![0.0; d_out * rank], rank, d_in, d_out }
            }
        };
        if (module.d_in, module.d_out) != (d_in, d_out) {
            return Err(VlmError::ShapeMismatch {
                name: format!("adapter module `{}`", module.peft_path),
                path: prefix.into(),
                found: vec![module.d_out, module.d_in],
                expected: vec![d_out, d_in],
            });
        }
        b.used.insert(path.clone());
        let scaling = b.set.config().scaling_for(&module.peft_path);
        if self.plan.merge {
            return Ok(LayerLora::Merge(merged_delta(&module, scaling)));
        }
        let info = LoraModuleInfo { path, peft_path: module.peft_path, rank: module.rank, d_in, d_out, scaling };
        let pair = LoraPair {
            a: Tensor::from_data(TensorData::new(module.a, [module.rank, d_in]), &self.device),
            b: Tensor::from_data(TensorData::new(module.b, [d_out, module.rank]), &self.device),
        };
        Ok(LayerLora::Slot(b.set.push(info, pair)))
    }

    /// The adapters applied at run time (`None` when merged), after checking that every module of
    /// a loaded adapter found its layer.
    pub(crate) fn finish(self) -> Result<Option<LoraSet>> {
        let b = self.building.into_inner().expect("not poisoned");
        if let LoraSource::Adapter(adapter) = &self.plan.source {
            let unused: Vec<&str> = adapter
                .modules
                .iter()
                .filter(|(p, _)| !b.used.contains(p))
                .map(|(_, m)| m.peft_path.as_str())
                .collect();
            if !unused.is_empty() {
                return Err(VlmError::Unsupported(format!(
                    "the adapter has {} modules this model does not have (an adapter for another base model?), e.g. `{}`",
                    unused.len(),
                    unused[0]
                )));
            }
        }
        Ok((!self.plan.merge).then_some(b.set))
    }
}

/// `scaling · B·A`, `[out, in]`.
fn merged_delta(m: &AdapterModule, scaling: f64) -> Vec<f32> {
    let mut delta = vec![0f32; m.d_out * m.d_in];
    for o in 0..m.d_out {
        let row = &mut delta[o * m.d_in..(o + 1) * m.d_in];
        for k in 0..m.rank {
            let coef = (m.b[o * m.rank + k] as f64 * scaling) as f32;
            for (d, a) in row.iter_mut().zip(&m.a[k * m.d_in..(k + 1) * m.d_in]) {
                *d += coef * a;
            }
        }
    }
    delta
}
