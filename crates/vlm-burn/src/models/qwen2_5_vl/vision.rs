//! The windowed vision transformer and the patch merger (`visual.*`).

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::{QwenPixels, QwenVisionConfig};
use crate::error::{Result, VlmError};
use crate::loading::Weights;
use crate::nn::rope::inverse_frequencies;
use crate::nn::{Activation, AttentionMask, GatedMlp, Linear, RmsNorm, RmsNormKind, RopeAngles, attend};
use crate::nn::{merge_heads, split_heads};

/// The vision blocks' and the merger's RMSNorm epsilon (hard-coded in transformers).
const VISION_NORM_EPS: f64 = 1e-6;

/// Where the tokens of a batch of images go in the vision tower.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WindowLayout {
    /// Merge units in window order (`window_index`): entry `k` is the merge-block-order index
    /// of the unit placed `k`-th.
    pub window_index: Vec<usize>,
    /// Window boundaries in patches, window order (`cu_window_seqlens`, empty windows dropped).
    pub window_bounds: Vec<usize>,
    /// Frame boundaries in patches (the segments of full-attention blocks).
    pub frame_bounds: Vec<usize>,
    /// `(row, col)` on the patch grid of each patch, merge-block order.
    pub positions: Vec<[usize; 2]>,
}

impl WindowLayout {
    /// The layout of images with patch grids `grids`, merge factor `m` and windows of `ws×ws`
    /// merge units.
    pub fn new(grids: &[[usize; 3]], m: usize, ws: usize) -> Result<Self> {
        let mut layout = WindowLayout {
            window_index: Vec::new(),
            window_bounds: vec![0],
            frame_bounds: vec![0],
            positions: Vec::new(),
        };
        let mut offset = 0;
        for &[t, gh, gw] in grids {
            if !gh.is_multiple_of(m) || !gw.is_multiple_of(m) || t == 0 || gh == 0 || gw == 0 {
                return Err(VlmError::Image(format!("image grid {t}×{gh}×{gw} is not a positive multiple of {m}")));
            }
            let (lh, lw) = (gh / m, gw / m);
            for frame in 0..t {
                layout.push_windows(offset + frame * lh * lw, lh, lw, m, ws);
                layout.frame_bounds.push(layout.frame_bounds.last().copied().unwrap_or(0) + gh * gw);
                layout.push_positions(lh, lw, m);
            }
            offset += t * lh * lw;
        }
        Ok(layout)
    }

    /// Windows of one frame, row-major over windows and inside each window.
    fn push_windows(&mut self, offset: usize, lh: usize, lw: usize, m: usize, ws: usize) {
        for wy in 0..lh / ws + 1 {
            for wx in 0..lw / ws + 1 {
                let before = self.window_index.len();
                for y in wy * ws..((wy + 1) * ws).min(lh) {
                    for x in wx * ws..((wx + 1) * ws).min(lw) {
                        self.window_index.push(offset + y * lw + x);
                    }
                }
                let units = self.window_index.len() - before;
                if units > 0 {
                    let last = self.window_bounds.last().copied().unwrap_or(0);
                    self.window_bounds.push(last + units * m * m);
                }
            }
        }
    }

    /// Patch-grid coordinates of one frame in merge-block order.
    fn push_positions(&mut self, lh: usize, lw: usize, m: usize) {
        for by in 0..lh {
            for bx in 0..lw {
                for i in 0..m {
                    for j in 0..m {
                        self.positions.push([by * m + i, bx * m + j]);
                    }
                }
            }
        }
    }

    /// Patch permutation into window order (each unit's `unit` patches stay together).
    pub fn patch_order(&self, unit: usize) -> Vec<usize> {
        self.window_index.iter().flat_map(|&u| u * unit..(u + 1) * unit).collect()
    }

    /// The inverse of `window_index`: where each merge-block-order unit sits in window order.
    pub fn restore_order(&self) -> Vec<usize> {
        let mut inverse = vec![0; self.window_index.len()];
        for (k, &u) in self.window_index.iter().enumerate() {
            inverse[u] = k;
        }
        inverse
    }
}

/// An index tensor on `device`.
pub(super) fn index_tensor(indices: &[usize], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(indices.iter().map(|&i| i as i64).collect(), [indices.len()]), device)
}

struct VisionBlock {
    norm1: RmsNorm,
    qkv: Linear,
    proj: Linear,
    norm2: RmsNorm,
    mlp: GatedMlp,
}

impl VisionBlock {
    fn load(w: &Weights, p: &str, c: &QwenVisionConfig) -> Result<Self> {
        let d = c.hidden_size;
        Ok(VisionBlock {
            norm1: RmsNorm::load(w, &format!("{p}.norm1"), d, VISION_NORM_EPS, RmsNormKind::Scale)?,
            qkv: Linear::load(w, &format!("{p}.attn.qkv"), d, 3 * d, true)?,
            proj: Linear::load(w, &format!("{p}.attn.proj"), d, d, true)?,
            norm2: RmsNorm::load(w, &format!("{p}.norm2"), d, VISION_NORM_EPS, RmsNormKind::Scale)?,
            mlp: GatedMlp::load(w, &format!("{p}.mlp"), d, c.intermediate_size, true, c.activation)?,
        })
    }

    /// `x += attn(norm1 x)` attending only inside each `[bounds[i], bounds[i+1])` segment;
    /// `x += mlp(norm2 x)`. `x` is `[1, n, D]` in window order.
    fn forward(&self, x: Tensor<3>, rope: &RopeAngles, bounds: &[usize], c: &QwenVisionConfig) -> Tensor<3> {
        let [_, n, d] = x.dims();
        let (heads, hd) = (c.num_heads, c.head_dim());
        let qkv = self.qkv.forward(self.norm1.forward(x.clone())).reshape([1, n, 3, d]);
        let part = |i: usize| split_heads(qkv.clone().narrow(2, i, 1).reshape([1, n, d]), heads, hd);
        let (q, k, v) = (rope.apply(part(0)), rope.apply(part(1)), part(2));
        let scale = (hd as f64).powf(-0.5);
        let segments: Vec<Tensor<4>> = bounds
            .windows(2)
            .map(|s| {
                let (start, len) = (s[0], s[1] - s[0]);
                let slice = |t: &Tensor<4>| t.clone().narrow(2, start, len);
                attend(slice(&q), slice(&k), slice(&v), &AttentionMask::Full, scale)
            })
            .collect();
        let x = x + self.proj.forward(merge_heads(Tensor::cat(segments, 2)));
        let mlp = self.mlp.forward(self.norm2.forward(x.clone()));
        x + mlp
    }
}

/// The vision tower and patch merger (`visual.*`).
pub struct QwenVision {
    /// Its hyper-parameters.
    pub config: QwenVisionConfig,
    patch_embed: Linear,
    blocks: Vec<VisionBlock>,
    ln_q: RmsNorm,
    merger_fc1: Linear,
    merger_fc2: Linear,
    inv_freq: Vec<f64>,
}

/// What the vision tower computed for a batch of images.
#[derive(Debug, Clone)]
pub struct VisionOutput {
    /// Merger output `[Σ t·h·w / m², out_hidden]` in merge-block order (the image features).
    pub features: Tensor<2>,
    /// When asked for: the patch embeddings and each block's output, `[n, D]` in window order.
    pub hidden_states: Vec<Tensor<2>>,
    /// The token layout used.
    pub layout: WindowLayout,
}

impl QwenVision {
    /// Loads the tower whose tensors start with `prefix` (`visual.`).
    pub fn load(w: &Weights, prefix: &str, config: QwenVisionConfig) -> Result<Self> {
        let c = &config;
        let (d, p, t) = (c.hidden_size, c.patch_size, c.temporal_patch_size);
        let conv = w.tensor::<5>(&format!("{prefix}patch_embed.proj.weight"), [d, c.in_channels, t, p, p])?;
        let patch_embed = Linear::from_weight(conv.reshape([d, c.row_len()]), None);
        let blocks = (0..c.depth)
            .map(|i| VisionBlock::load(w, &format!("{prefix}blocks.{i}"), c))
            .collect::<Result<Vec<_>>>()?;
        let merged = d * c.merge_unit();
        let ln_q = RmsNorm::load(w, &format!("{prefix}merger.ln_q"), d, VISION_NORM_EPS, RmsNormKind::Scale)?;
        let merger_fc1 = Linear::load(w, &format!("{prefix}merger.mlp.0"), merged, merged, true)?;
        let merger_fc2 = Linear::load(w, &format!("{prefix}merger.mlp.2"), merged, c.out_hidden_size, true)?;
        let inv_freq = inverse_frequencies(c.head_dim() / 2, c.rope_theta, 1.0);
        Ok(QwenVision { config, patch_embed, blocks, ln_q, merger_fc1, merger_fc2, inv_freq })
    }

    /// Runs the tower on preprocessed images; `keep_hidden` also returns per-block states.
    pub fn forward(&self, pixels: &QwenPixels, keep_hidden: bool) -> Result<VisionOutput> {
        let c = &self.config;
        let layout = WindowLayout::new(&pixels.grids, c.spatial_merge_size, c.window_units())?;
        let [n, row_len] = pixels.rows.dims();
        if row_len != c.row_len() || n != layout.positions.len() {
            return Err(VlmError::Image(format!(
                "pixel rows are {n}×{row_len}, the grids {:?} need {}×{}",
                pixels.grids,
                layout.positions.len(),
                c.row_len()
            )));
        }
        let device = pixels.rows.device();
        let order = layout.patch_order(c.merge_unit());
        let x = self.patch_embed.forward_2d(pixels.rows.clone()).select(0, index_tensor(&order, &device));
        let rope = self.rope(&layout, &order, &device);
        let mut x: Tensor<3> = x.unsqueeze();
        let mut hidden_states = Vec::new();
        for (i, block) in self.blocks.iter().enumerate() {
            if keep_hidden {
                hidden_states.push(x.clone().reshape([n, c.hidden_size]));
            }
            let full = c.fullatt_block_indexes.contains(&i);
            x = block.forward(x, &rope, if full { &layout.frame_bounds } else { &layout.window_bounds }, c);
        }
        if keep_hidden {
            hidden_states.push(x.clone().reshape([n, c.hidden_size]));
        }
        let features = self.merge(x).select(0, index_tensor(&layout.restore_order(), &device));
        Ok(VisionOutput { features, hidden_states, layout })
    }

    /// 2-D RoPE tables of the patches in window order: `[row·inv_freq, col·inv_freq]`.
    fn rope(&self, layout: &WindowLayout, order: &[usize], device: &Device) -> RopeAngles {
        let half: Vec<f64> = order
            .iter()
            .flat_map(|&p| {
                let [row, col] = layout.positions[p];
                let rows = self.inv_freq.iter().map(move |f| row as f64 * f);
                rows.chain(self.inv_freq.iter().map(move |f| col as f64 * f))
            })
            .collect();
        RopeAngles::from_half_angles(&half, order.len(), device)
    }

    /// The patch merger: RMSNorm, `m²` consecutive rows concatenated, Linear → GELU → Linear.
    fn merge(&self, x: Tensor<3>) -> Tensor<2> {
        let [_, n, d] = x.dims();
        let unit = self.config.merge_unit();
        let h = self.ln_q.forward(x).reshape([n / unit, d * unit]);
        self.merger_fc2.forward_2d(Activation::Gelu.apply(self.merger_fc1.forward_2d(h)))
    }
}
