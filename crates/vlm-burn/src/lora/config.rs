//! `adapter_config.json` as PEFT writes it, reduced to the fields that change the math, with
//! the combinations mmbt does not implement refused by name.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Result, VlmError};

/// Which linear layers get an adapter.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TargetModules {
    /// PEFT's `"all-linear"`: every linear layer except the output head.
    AllLinear(String),
    /// Module-name suffixes (`q_proj`, `attn.proj`, `mlp.0`).
    Names(Vec<String>),
}

impl TargetModules {
    /// PEFT's `"all-linear"`.
    pub fn all_linear() -> Self {
        TargetModules::AllLinear("all-linear".into())
    }

    /// Whether the module at dotted `path` is targeted. A name matches when it equals the path or
    /// is a dot-separated suffix of it, as PEFT's list form does; the output head is never
    /// targeted by `all-linear`.
    pub fn matches(&self, path: &str) -> bool {
        match self {
            TargetModules::AllLinear(_) => !path.ends_with("lm_head"),
            TargetModules::Names(names) => names.iter().any(|n| suffix_match(path, n)),
        }
    }
}

/// `path == name` or `path` ends with `.name`.
pub(crate) fn suffix_match(path: &str, name: &str) -> bool {
    path == name || path.strip_suffix(name).is_some_and(|rest| rest.ends_with('.'))
}

/// The LoRA hyper-parameters of an adapter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoraConfig {
    /// Always `"LORA"`.
    pub peft_type: String,
    /// Rank.
    pub r: usize,
    /// Scale numerator: the update is `lora_alpha / r · B·A` (or `/ √r` with rsLoRA).
    pub lora_alpha: f64,
    /// Dropout on the adapter input during training.
    #[serde(default)]
    pub lora_dropout: f64,
    /// The targeted modules.
    pub target_modules: TargetModules,
    /// Module-name suffixes excluded from the targets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exclude_modules: Option<Vec<String>>,
    /// rsLoRA scaling `alpha / √r`.
    #[serde(default)]
    pub use_rslora: bool,
    /// Per-module rank overrides (module-name suffix → rank).
    #[serde(default)]
    pub rank_pattern: BTreeMap<String, usize>,
    /// Per-module alpha overrides.
    #[serde(default)]
    pub alpha_pattern: BTreeMap<String, f64>,
    /// Must be `"none"`.
    #[serde(default = "bias_none")]
    pub bias: String,
    /// Must be false (Conv1D-style transposed storage).
    #[serde(default)]
    pub fan_in_fan_out: bool,
    /// Must be false (DoRA is not implemented).
    #[serde(default)]
    pub use_dora: bool,
    /// Must be empty (fully trained module copies are not implemented).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modules_to_save: Option<Vec<String>>,
    /// The base checkpoint the adapter was trained on, when recorded.
    #[serde(default)]
    pub base_model_name_or_path: Option<String>,
    /// PEFT's task type (`CAUSAL_LM`), when recorded.
    #[serde(default)]
    pub task_type: Option<String>,
    /// Whether the adapter was saved for inference.
    #[serde(default)]
    pub inference_mode: bool,
}

fn bias_none() -> String {
    "none".into()
}

impl LoraConfig {
    /// The paper's adapters: r = 16, α = 16, no dropout, every linear layer.
    pub fn paper() -> Self {
        Self::new(16, 16.0, TargetModules::all_linear())
    }

    /// An adapter of rank `r` and scale numerator `alpha` on `targets`.
    pub fn new(r: usize, alpha: f64, targets: TargetModules) -> Self {
        LoraConfig {
            peft_type: "LORA".into(),
            r,
            lora_alpha: alpha,
            lora_dropout: 0.0,
            target_modules: targets,
            exclude_modules: None,
            use_rslora: false,
            rank_pattern: BTreeMap::new(),
            alpha_pattern: BTreeMap::new(),
            bias: bias_none(),
            fan_in_fan_out: false,
            use_dora: false,
            modules_to_save: None,
            base_model_name_or_path: None,
            task_type: Some("CAUSAL_LM".into()),
            inference_mode: true,
        }
    }

    /// Reads and checks `adapter_config.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| VlmError::io(path, e))?;
        let config: LoraConfig = serde_json::from_str(&text)
            .map_err(|e| VlmError::bad_config(path, format!("not a PEFT LoRA config: {e}")))?;
        config.check().map_err(|m| VlmError::bad_config(path, m))?;
        Ok(config)
    }

    /// Refuses settings whose math mmbt does not implement.
    pub fn check(&self) -> std::result::Result<(), String> {
        if self.peft_type != "LORA" {
            return Err(format!("peft_type `{}` is not LORA", self.peft_type));
        }
        if self.r == 0 {
            return Err("rank r = 0".into());
        }
        if !(0.0..1.0).contains(&self.lora_dropout) {
            return Err(format!("lora_dropout {} is outside [0, 1)", self.lora_dropout));
        }
        let unsupported = [
            (self.use_dora, "use_dora (DoRA)"),
            (self.fan_in_fan_out, "fan_in_fan_out (Conv1D storage)"),
            (self.bias != "none", "bias other than \"none\""),
            (self.modules_to_save.as_ref().is_some_and(|m| !m.is_empty()), "modules_to_save"),
        ];
        match unsupported.iter().find(|(on, _)| *on) {
            Some((_, what)) => Err(format!("{what} is not supported")),
            None => Ok(()),
        }
    }

    /// Whether the module at `path` gets an adapter.
    pub fn targets(&self, path: &str) -> bool {
        self.target_modules.matches(path) && !self.exclude_modules.iter().flatten().any(|n| suffix_match(path, n))
    }

    /// The rank of the module at `path` (`rank_pattern` overrides `r`).
    pub fn rank_for(&self, path: &str) -> usize {
        pattern_value(&self.rank_pattern, path).unwrap_or(self.r)
    }

    /// The update scale of the module at `path`: `alpha / r`, or `alpha / √r` with rsLoRA.
    pub fn scaling_for(&self, path: &str) -> f64 {
        let alpha = pattern_value(&self.alpha_pattern, path).unwrap_or(self.lora_alpha);
        let r = self.rank_for(path) as f64;
        if self.use_rslora { alpha / r.sqrt() } else { alpha / r }
    }

    /// The JSON PEFT reads back.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a LoRA config serialises")
    }
}

/// The value of the longest pattern key that is a suffix of `path`.
fn pattern_value<T: Copy>(patterns: &BTreeMap<String, T>, path: &str) -> Option<T> {
    patterns.iter().filter(|(k, _)| suffix_match(path, k)).max_by_key(|(k, _)| k.len()).map(|(_, v)| *v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_on_dotted_suffixes_only() {
        let t = TargetModules::Names(vec!["q_proj".into(), "attn.proj".into(), "mlp.0".into()]);
        assert!(t.matches("model.layers.0.self_attn.q_proj"));
        assert!(t.matches("visual.blocks.1.attn.proj"));
        assert!(t.matches("visual.merger.mlp.0"));
        assert!(!t.matches("model.layers.0.self_attn.xq_proj"));
        assert!(!t.matches("visual.blocks.1.attn.qkv"));
        assert!(!t.matches("visual.merger.mlp.2"));
        assert!(TargetModules::all_linear().matches("model.layers.3.mlp.down_proj"));
        assert!(!TargetModules::all_linear().matches("lm_head"));
    }

    #[test]
    fn patterns_override_rank_and_alpha() {
        let mut c = LoraConfig::new(8, 16.0, TargetModules::all_linear());
        c.rank_pattern.insert("down_proj".into(), 4);
        c.alpha_pattern.insert("layers.0.mlp.down_proj".into(), 2.0);
        assert_eq!(c.rank_for("model.layers.1.mlp.down_proj"), 4);
        assert_eq!(c.scaling_for("model.layers.1.mlp.down_proj"), 4.0);
        assert_eq!(c.scaling_for("model.layers.0.mlp.down_proj"), 0.5);
        assert_eq!(c.scaling_for("model.layers.0.mlp.up_proj"), 2.0);
        c.use_rslora = true;
        assert_eq!(c.scaling_for("model.layers.0.mlp.up_proj"), 16.0 / 8f64.sqrt());
    }

    #[test]
    fn unsupported_settings_are_refused_by_name() {
        let mut c = LoraConfig::paper();
        c.use_dora = true;
        assert!(c.check().unwrap_err().contains("DoRA"));
        let json = r#"{"peft_type":"LORA","r":4,"lora_alpha":4,"target_modules":"all-linear","bias":"all"}"#;
        let c: LoraConfig = serde_json::from_str(json).unwrap();
        assert!(c.check().unwrap_err().contains("bias"));
    }
}
