//! The adapters of a loaded model on its device, shared with the layers that apply them, so
//! that training can replace the matrices without rebuilding the model.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, RwLock};

use burn::tensor::{Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::adapter::{AdapterModule, BasePrecision, LoraAdapter};
use super::config::LoraConfig;
use super::module_path::ModulePath;
use crate::error::Result;
use crate::nn::to_vec;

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

/// Adapter dropout while it is on: the drop probability, the draw's seed and how many masks the
/// draw has handed out (each adapter call takes the next, so masks follow the forward order).
#[derive(Debug, Clone, Copy)]
struct DropoutDraw {
    p: f64,
    seed: u64,
    calls: u64,
}

type Dropout = Arc<Mutex<Option<DropoutDraw>>>;

/// Every active adapter of a model.
#[derive(Debug, Clone)]
pub struct LoraSet {
    config: LoraConfig,
    modules: Vec<LoraModuleInfo>,
    params: Shared,
    dropout: Dropout,
}

/// A layer's handle on its adapter: `scaling · (x·Aᵀ)·Bᵀ` lands on output columns
/// `offset..offset + d_out` of the layer.
#[derive(Debug, Clone)]
pub(crate) struct LoraSlot {
    params: Shared,
    dropout: Dropout,
    index: usize,
    scaling: f64,
    pub(crate) offset: usize,
}

impl LoraSlot {
    /// The update for `[rows, in]` inputs: `[rows, d_out]`; with dropout on, PEFT's
    /// `B·A·dropout(x)`.
    pub(crate) fn delta(&self, x: Tensor<2>) -> Tensor<2> {
        let pair = self.params.read().expect("LoRA parameters are never poisoned")[self.index].clone();
        let x = match self.next_mask() {
            Some((p, seed)) => drop_inputs(x, p, seed),
            None => x,
        };
        // Scaled at rank width rather than output width: the same products, a smaller pass.
        x.matmul(pair.a.transpose()).mul_scalar(self.scaling).matmul(pair.b.transpose())
    }

    /// The drop probability and the seed of this call's mask, while dropout is on.
    fn next_mask(&self) -> Option<(f64, u64)> {
        let mut draw = self.dropout.lock().expect("never poisoned");
        let d = draw.as_mut()?;
        d.calls += 1;
        Some((d.p, d.seed ^ d.calls.wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }
}

/// `x` with each element zeroed with probability `p` and the rest scaled by `1 / (1 - p)`
/// (inverted dropout, as torch's), the mask drawn from `seed`.
fn drop_inputs(x: Tensor<2>, p: f64, seed: u64) -> Tensor<2> {
    let [rows, cols] = x.dims();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let keep = (1.0 / (1.0 - p)) as f32;
    let mask: Vec<f32> = (0..rows * cols).map(|_| if rng.random::<f64>() < p { 0.0 } else { keep }).collect();
    let mask = Tensor::<2>::from_data(TensorData::new(mask, [rows, cols]), &x.device());
    x * mask
}

impl LoraSet {
    pub(crate) fn new(config: LoraConfig) -> Self {
        LoraSet { config, modules: Vec::new(), params: Arc::default(), dropout: Arc::default() }
    }

    /// Adds a module and returns the slot its layer applies.
    pub(crate) fn push(&mut self, info: LoraModuleInfo, pair: LoraPair) -> LoraSlot {
        let index = self.modules.len();
        let slot = LoraSlot {
            params: self.params.clone(),
            dropout: self.dropout.clone(),
            index,
            scaling: info.scaling,
            offset: 0,
        };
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

    /// Turns adapter dropout (the config's `lora_dropout`) on for the forwards that follow, the
    /// masks drawn from `seed` in call order, or off with `None`. Off unless training turns it
    /// on; a no-op when `lora_dropout` is 0.
    pub fn set_dropout(&self, seed: Option<u64>) {
        let p = self.config.lora_dropout;
        *self.dropout.lock().expect("never poisoned") =
            seed.filter(|_| p > 0.0).map(|seed| DropoutDraw { p, seed, calls: 0 });
    }

    /// Trainable parameters in all.
    pub fn num_params(&self) -> usize {
        self.modules.iter().map(|m| m.rank * (m.d_in + m.d_out)).sum()
    }

    /// Copies the matrices to the host as a PEFT adapter trained beside a base of `trained_base`.
    pub fn to_adapter(&self, trained_base: BasePrecision) -> Result<LoraAdapter> {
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
        Ok(LoraAdapter { config: self.config.clone(), modules, trained_base: Some(trained_base) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    #[test]
    fn dropout_zeroes_about_p_of_the_inputs_and_keeps_the_expectation() {
        let device = Device::flex();
        let x = Tensor::<2>::ones([64, 256], &device);
        let mut zeroed = 0usize;
        let mut mean = vec![0f64; 64 * 256];
        let draws = 200;
        for seed in 0..draws {
            let v: Vec<f32> = drop_inputs(x.clone(), 0.25, seed).into_data().convert::<f32>().try_into_vec().unwrap();
            zeroed += v.iter().filter(|&&e| e == 0.0).count();
            assert!(v.iter().all(|&e| e == 0.0 || (e - 4.0 / 3.0).abs() < 1e-6), "kept inputs scale by 1/(1-p)");
            mean.iter_mut().zip(&v).for_each(|(m, &e)| *m += f64::from(e) / draws as f64);
        }
        let share = zeroed as f64 / (64.0 * 256.0 * draws as f64);
        assert!((share - 0.25).abs() < 0.005, "dropped share {share}");
        let avg = mean.iter().sum::<f64>() / mean.len() as f64;
        assert!((avg - 1.0).abs() < 0.005, "mean of the dropped inputs {avg}");
        let same =
            |seed| drop_inputs(x.clone(), 0.25, seed).into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
        assert_eq!(same(7), same(7), "a seed gives one mask");
        assert_ne!(same(7), same(8));
    }
}
