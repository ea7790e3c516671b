//! Matching adapter module names to layers across naming generations.
//!
//! PEFT names a module by its path in the in-memory model of the transformers version that
//! trained it (`model.language_model.layers.0.mlp.down_proj` with transformers 5), while a
//! checkpoint may use another tree (`language_model.model.layers.0…` or `model.layers.0…`).
//! Both reduce to the same [`ModulePath`]: the tower and the path below the tower's root.

use std::fmt;

/// The part of a VLM a module belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Tower {
    /// The language model.
    Text,
    /// The vision encoder (and Qwen's merger, which lives under it).
    Vision,
    /// SmolVLM's connector.
    Connector,
}

/// A module's place independent of the checkpoint's naming generation.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ModulePath {
    /// The tower.
    pub tower: Tower,
    /// The dotted path below the tower root (`layers.0.self_attn.q_proj`).
    pub rest: String,
}

const VISION_ROOTS: [&str; 3] = ["vision_model", "vision_tower", "visual"];
const TEXT_ROOTS: [&str; 3] = ["model", "language_model", "text_model"];

impl ModulePath {
    /// Reduces a dotted module path (a checkpoint prefix, or a PEFT name without
    /// `base_model.model.` and the `.lora_A.weight` tail).
    pub fn of(path: &str) -> Self {
        let segments: Vec<&str> = path.split('.').collect();
        let after = |i: usize| segments[i + 1..].join(".");
        if let Some(i) = segments.iter().rposition(|s| VISION_ROOTS.contains(s)) {
            return ModulePath { tower: Tower::Vision, rest: after(i) };
        }
        if let Some(i) = segments.iter().position(|s| *s == "connector") {
            return ModulePath { tower: Tower::Connector, rest: after(i) };
        }
        if let Some(i) = segments.iter().position(|s| *s == "layers") {
            return ModulePath { tower: Tower::Text, rest: segments[i..].join(".") };
        }
        let skip = segments.iter().take_while(|s| TEXT_ROOTS.contains(s)).count();
        ModulePath { tower: Tower::Text, rest: segments[skip..].join(".") }
    }
}

impl fmt::Display for ModulePath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}:{}", self.tower, self.rest)
    }
}

/// Where each tower sits in a family's transformers-5 module tree: the prefix PEFT names of new
/// adapters get, so that PEFT loads them onto the Hugging Face model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeftRoots {
    /// Prefix of language-model modules.
    pub text: &'static str,
    /// Prefix of vision modules.
    pub vision: &'static str,
    /// Prefix of connector modules.
    pub connector: &'static str,
}

impl PeftRoots {
    /// The roots of a `config.json` `model_type` (`llama`, `smolvlm`, `gemma3`, `qwen2_5_vl`).
    pub fn for_model_type(model_type: &str) -> Self {
        match model_type {
            "smolvlm" | "idefics3" => {
                PeftRoots { text: "model.text_model.", vision: "model.vision_model.", connector: "model.connector." }
            }
            "gemma3" | "qwen2_5_vl" => PeftRoots {
                text: "model.language_model.",
                vision: if model_type == "gemma3" { "model.vision_tower." } else { "model.visual." },
                connector: "model.connector.",
            },
            _ => PeftRoots { text: "model.", vision: "model.vision_model.", connector: "model.connector." },
        }
    }

    /// The PEFT module path of `module` (without `base_model.model.`).
    pub fn peft_path(&self, module: &ModulePath) -> String {
        let root = match module.tower {
            Tower::Text => self.text,
            Tower::Vision => self.vision,
            Tower::Connector => self.connector,
        };
        format!("{root}{}", module.rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn of(p: &str) -> (Tower, String) {
        let m = ModulePath::of(p);
        (m.tower, m.rest)
    }

    #[test]
    fn checkpoint_and_peft_generations_agree() {
        let pairs = [
            ("language_model.model.layers.0.self_attn.q_proj", "model.language_model.layers.0.self_attn.q_proj"),
            ("model.layers.1.mlp.down_proj", "model.language_model.layers.1.mlp.down_proj"),
            ("model.layers.1.mlp.down_proj", "model.layers.1.mlp.down_proj"),
            ("vision_tower.encoder.layers.0.mlp.fc1", "model.vision_tower.encoder.layers.0.mlp.fc1"),
            ("vision_tower.vision_model.encoder.layers.0.mlp.fc1", "model.vision_tower.encoder.layers.0.mlp.fc1"),
            ("visual.blocks.0.attn.qkv", "model.visual.blocks.0.attn.qkv"),
            ("visual.merger.mlp.0", "model.visual.merger.mlp.0"),
            ("model.connector.modality_projection.proj", "model.connector.modality_projection.proj"),
        ];
        for (checkpoint, peft) in pairs {
            assert_eq!(of(checkpoint), of(peft), "{checkpoint} vs {peft}");
        }
        assert_eq!(of("model.text_model.layers.2.self_attn.o_proj"), (Tower::Text, "layers.2.self_attn.o_proj".into()));
        assert_eq!(of("visual.blocks.0.attn.proj").0, Tower::Vision);
        assert_ne!(
            of("model.vision_model.encoder.layers.0.self_attn.q_proj"),
            of("model.text_model.layers.0.self_attn.q_proj")
        );
        assert_eq!(of("lm_head"), (Tower::Text, "lm_head".into()));
    }

    #[test]
    fn new_adapters_get_transformers_5_names() {
        let m = ModulePath::of("language_model.model.layers.3.mlp.up_proj");
        assert_eq!(PeftRoots::for_model_type("gemma3").peft_path(&m), "model.language_model.layers.3.mlp.up_proj");
        let v = ModulePath::of("visual.blocks.0.attn.qkv");
        assert_eq!(PeftRoots::for_model_type("qwen2_5_vl").peft_path(&v), "model.visual.blocks.0.attn.qkv");
        let t = ModulePath::of("model.layers.0.self_attn.q_proj");
        assert_eq!(PeftRoots::for_model_type("llama").peft_path(&t), "model.layers.0.self_attn.q_proj");
    }
}
