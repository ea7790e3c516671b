//! LoRA adapters as PEFT defines them: `h = W·x + b + scaling · B·(A·x)`, read from and written
//! to PEFT directories, injected into the linear layers of every tower by target-module
//! patterns, applied beside the (possibly NF4) base weight or merged into it.

pub mod adapter;
pub mod config;
mod inject;
pub mod module_path;
pub mod params;

pub use adapter::{AdapterDtype, AdapterModule, BasePrecision, LoraAdapter, PEFT_PREFIX, TRAINED_BASE_FILE};
pub use config::{LoraConfig, TargetModules};
pub(crate) use inject::{LayerLora, LoraInjector};
pub use inject::{LoraPlan, LoraSource};
pub use module_path::{ModulePath, PeftRoots, Tower};
pub(crate) use params::LoraSlot;
pub use params::{LoraModuleInfo, LoraPair, LoraSet};
