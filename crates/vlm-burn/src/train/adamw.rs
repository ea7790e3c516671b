//! AdamW with torch's update rule (`torch.optim.AdamW`, `foreach=False`), over the adapter
//! matrices as plain tensors: the models are not burn `Module`s, and the step has to equal
//! torch's for the parity golden (ε outside the square root, bias corrections as torch applies
//! them, decoupled weight decay before the moment update).

use burn::tensor::Tensor;

/// The optimiser's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamWConfig {
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε, added to `√v̂`.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    /// torch's defaults with the Hugging Face Trainer's weight decay of 0.
    fn default() -> Self {
        AdamWConfig { beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 }
    }
}

/// AdamW state: step count and both moments per parameter.
#[derive(Debug, Clone)]
pub struct AdamW {
    /// The hyper-parameters.
    pub config: AdamWConfig,
    /// Steps taken.
    pub step: u64,
    /// First moments, one per parameter.
    pub m: Vec<Tensor<2>>,
    /// Second moments.
    pub v: Vec<Tensor<2>>,
}

impl AdamW {
    /// Fresh state for parameters shaped like `params`.
    pub fn new(config: AdamWConfig, params: &[Tensor<2>]) -> Self {
        let zeros = |p: &Tensor<2>| Tensor::zeros(p.dims(), &p.device());
        AdamW { config, step: 0, m: params.iter().map(zeros).collect(), v: params.iter().map(zeros).collect() }
    }

    /// One update at learning rate `lr`: returns the new parameters.
    pub fn step(&mut self, lr: f64, params: Vec<Tensor<2>>, grads: Vec<Tensor<2>>) -> Vec<Tensor<2>> {
        assert_eq!(params.len(), self.m.len(), "one gradient per parameter");
        self.step += 1;
        let c = self.config;
        let t = self.step as i32;
        let step_size = lr / (1.0 - c.beta1.powi(t));
        let bias2_sqrt = (1.0 - c.beta2.powi(t)).sqrt();
        let mut out = Vec::with_capacity(params.len());
        for (i, (p, g)) in params.into_iter().zip(grads).enumerate() {
            let p = if c.weight_decay != 0.0 { p.mul_scalar(1.0 - lr * c.weight_decay) } else { p };
            let m = self.m[i].clone().mul_scalar(c.beta1) + g.clone().mul_scalar(1.0 - c.beta1);
            let v = self.v[i].clone().mul_scalar(c.beta2) + (g.clone() * g).mul_scalar(1.0 - c.beta2);
            let denom = v.clone().sqrt().div_scalar(bias2_sqrt).add_scalar(c.eps);
            out.push(p - (m.clone() / denom).mul_scalar(step_size));
            self.m[i] = m;
            self.v[i] = v;
        }
        out
    }
}

/// The learning rate of optimiser step `step` (0-based) out of `total`, with `warmup` steps of
/// linear warm-up from 0 and then linear decay to 0 — `get_linear_schedule_with_warmup` of
/// transformers, the Trainer's default.
pub fn linear_schedule(peak: f64, step: usize, warmup: usize, total: usize) -> f64 {
    if step < warmup {
        peak * step as f64 / warmup.max(1) as f64
    } else {
        peak * ((total.saturating_sub(step)) as f64 / (total.saturating_sub(warmup)).max(1) as f64).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn the_first_step_moves_each_weight_by_lr_against_its_gradient_sign() {
        let device = Device::flex();
        let p = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, -2.0, 0.5, 0.0], [2, 2]), &device);
        let g = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, -0.01, 2.0, 0.0], [2, 2]), &device);
        let mut opt = AdamW::new(AdamWConfig::default(), std::slice::from_ref(&p));
        let out = opt.step(1e-3, vec![p], vec![g]).remove(0).into_data().try_into_vec::<f32>().unwrap();
        // Step 1: m̂ = g, v̂ = g², so the update is lr·g/(|g| + ε).
        let want = [1.0 - 1e-3, -2.0 + 1e-3, 0.5 - 1e-3, 0.0];
        for (o, w) in out.iter().zip(want) {
            assert!((o - w).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    fn the_schedule_warms_up_then_decays_to_zero() {
        assert_eq!(linear_schedule(1.0, 0, 2, 10), 0.0);
        assert_eq!(linear_schedule(1.0, 1, 2, 10), 0.5);
        assert_eq!(linear_schedule(1.0, 2, 2, 10), 1.0);
        assert_eq!(linear_schedule(1.0, 6, 2, 10), 0.5);
        assert_eq!(linear_schedule(1.0, 10, 2, 10), 0.0);
        assert_eq!(linear_schedule(2.0, 0, 0, 4), 2.0);
    }
}
