//! The per-dataset key table: which image and instruction keys each source dataset uses, and
//! which split it belongs to (data: `data/dataset/keys.json`).

use serde::Deserialize;

/// The embedded key table of the 23 source datasets.
pub const KEYS_JSON: &str = include_str!("../../../../data/dataset/keys.json");

/// The keys and split of one dataset.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct DatasetKeys {
    /// Where the episode goes: `train` or `val`.
    pub split: String,
    /// The image feature (`steps/observation/image`); its last part after `observation/` names the camera.
    pub image_key: String,
    /// The configured instruction key, tried before the aliases; `None`: aliases only.
    pub instruction_key: Option<String>,
}

impl DatasetKeys {
    /// The camera inside `observation` that [`Self::image_key`] names.
    pub fn camera(&self) -> &str {
        let key = self.image_key.strip_prefix("steps/").unwrap_or(&self.image_key);
        match key.split_once("observation/") {
            Some((_, camera)) => camera,
            None => key.rsplit('/').next().unwrap_or(key),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
struct Entry {
    name: String,
    #[serde(flatten)]
    keys: DatasetKeys,
}

/// The table: entries matched by the longest name prefix, and a default.
#[derive(Debug, Clone, Deserialize)]
pub struct KeyTable {
    default: DatasetKeys,
    datasets: Vec<Entry>,
}

impl KeyTable {
    /// The embedded table.
    pub fn embedded() -> Self {
        serde_json::from_str(KEYS_JSON).expect("data/dataset/keys.json is valid")
    }

    /// The keys of the dataset named `name` (a TFDS name or a `<name>_<version>` folder id).
    pub fn lookup(&self, name: &str) -> &DatasetKeys {
        self.datasets
            .iter()
            .filter(|e| name.starts_with(&e.name))
            .max_by_key(|e| e.name.len())
            .map_or(&self.default, |e| &e.keys)
    }

    /// Number of datasets listed.
    pub fn len(&self) -> usize {
        self.datasets.len()
    }

    /// Whether no dataset is listed.
    pub fn is_empty(&self) -> bool {
        self.datasets.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_covers_the_papers_datasets_and_overrides() {
        let table = KeyTable::embedded();
        assert_eq!(table.len(), 23);
        let wrist = table.lookup("imperialcollege_sawyer_wrist_cam_0.1.0");
        assert_eq!(wrist.camera(), "wrist_image");
        assert_eq!(wrist.instruction_key.as_deref(), Some("steps/language_instruction"));
        let nyu = table.lookup("nyu_rot_dataset_converted_externally_to_rlds");
        assert_eq!((nyu.camera(), nyu.instruction_key.as_deref()), ("image", None));
        assert_eq!(table.lookup("jaco_play").instruction_key.as_deref(), Some("natural_language_instruction"));
        assert_eq!(table.lookup("tokyo_u_lsmo_converted_externally_to_rlds_0.1.0").split, "val");
        assert_eq!(table.lookup("utokyo_xarm_pick_and_place_0.1.0").split, "train");
        assert_eq!(table.lookup("unknown_dataset").camera(), "image");
    }
}
