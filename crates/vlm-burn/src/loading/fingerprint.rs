//! A content hash of a model on disk, so that a training run can tell whether it is resumed on
//! the base it started from.

use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::{Result, VlmError};

/// The SHA-256 (hex) of a model: a `.gguf` file's bytes, or for a directory the name and bytes of
/// each `.safetensors`, `.gguf` and `.json` file in it (config, tokenizer, chat template), in
/// name order.
pub fn model_sha256(path: &Path) -> Result<String> {
    let mut hasher = Sha256::new();
    if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|e| VlmError::io(path, e))?
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file() && matches!(p.extension().and_then(|e| e.to_str()), Some("safetensors" | "gguf" | "json"))
            })
            .collect();
        files.sort();
        for file in files {
            let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            hasher.update((name.len() as u64).to_le_bytes());
            hasher.update(name.as_bytes());
            hash_file(&file, &mut hasher)?;
        }
    } else {
        hash_file(path, &mut hasher)?;
    }
    Ok(format!("{:x}", hasher.finalize()))
}

fn hash_file(path: &Path, hasher: &mut Sha256) -> Result<()> {
    let mut file = std::fs::File::open(path).map_err(|e| VlmError::io(path, e))?;
    let mut buffer = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut buffer).map_err(|e| VlmError::io(path, e))?;
        if n == 0 {
            return Ok(());
        }
        hasher.update(&buffer[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_hash_follows_its_weights_and_config_but_not_other_files() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("config.json"), "{}").unwrap();
        std::fs::write(dir.path().join("model.safetensors"), [1u8, 2, 3]).unwrap();
        let first = model_sha256(dir.path()).unwrap();
        std::fs::write(dir.path().join("README.md"), "notes").unwrap();
        assert_eq!(model_sha256(dir.path()).unwrap(), first, "a README is not the model");
        std::fs::write(dir.path().join("model.safetensors"), [1u8, 2, 4]).unwrap();
        assert_ne!(model_sha256(dir.path()).unwrap(), first, "other weights");
        let file = dir.path().join("m.gguf");
        std::fs::write(&file, b"abc").unwrap();
        // SHA-256("abc")
        assert_eq!(model_sha256(&file).unwrap(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert!(model_sha256(&dir.path().join("missing.gguf")).is_err());
    }
}
