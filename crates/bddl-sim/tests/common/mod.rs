//! Helpers shared by the corpus tests.

use std::path::{Path, PathBuf};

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
