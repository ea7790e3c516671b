//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test binary uses a part

use std::path::{Path, PathBuf};

/// The reference data file `name`: `data/reference/<name>`, or `$MMBT_REFERENCE_DATA/<name>`
/// when that variable names another copy.
pub fn reference_text(name: &str) -> String {
    let dir = std::env::var_os("MMBT_REFERENCE_DATA")
        .map_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference"), PathBuf::from);
    let path = dir.join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `<dir>/<activity>/problem*.bddl`, sorted.
pub fn problem_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for activity in std::fs::read_dir(dir)? {
        let activity = activity?.path();
        if !activity.is_dir() {
            continue;
        }
        for file in std::fs::read_dir(&activity)? {
            let file = file?.path();
            let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.starts_with("problem") && name.ends_with(".bddl") {
                files.push(file);
            }
        }
    }
    files.sort();
    Ok(files)
}
