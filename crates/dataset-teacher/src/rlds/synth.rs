//! Synthetic TFDS/RLDS datasets, written as TFDS writes them, for demos and tests.

use super::example::{FeatureMap, FeatureValue, encode_example};
use super::tfrecord::write_record;
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The version every synthetic dataset gets (as the OXE datasets).
pub const VERSION: &str = "0.1.0";

/// One synthetic episode to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SynthEpisode {
    /// TFDS name of its dataset (`jaco_play`).
    pub dataset: String,
    /// Its instruction.
    pub instruction: String,
    /// Number of steps.
    pub steps: usize,
}

/// How to lay out a synthetic dataset.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    /// Frame width and height.
    pub frame_size: (u32, u32),
    /// Episodes per shard.
    pub shard_size: usize,
    /// Seed of the frame content.
    pub seed: u64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self { frame_size: (64, 48), shard_size: 8, seed: 0 }
    }
}

/// Built-in instructions used when none are given.
pub const DEFAULT_INSTRUCTIONS: [&str; 6] = [
    "pick up the red block",
    "put the cup on the plate",
    "open the drawer",
    "push the box to the left",
    "place the sponge in the sink",
    "close the microwave",
];

/// `n` episodes of the dataset `synthetic_tabletop` with the built-in instructions and 5 to 150
/// steps each, drawn with `seed`.
pub fn default_episodes(n: usize, seed: u64) -> Vec<SynthEpisode> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| SynthEpisode {
            dataset: "synthetic_tabletop".into(),
            instruction: DEFAULT_INSTRUCTIONS[i % DEFAULT_INSTRUCTIONS.len()].into(),
            steps: rng.random_range(5..=150),
        })
        .collect()
}

/// Writes the episodes under `out`, one TFDS directory `<out>/<dataset>/0.1.0/` per dataset, in
/// the order given (episode `i` of a dataset is its `i`-th episode in `episodes`). Returns the
/// dataset directories written.
pub fn write_datasets(out: &Path, episodes: &[SynthEpisode], options: &SynthOptions) -> std::io::Result<Vec<PathBuf>> {
    let mut datasets: Vec<&str> = episodes.iter().map(|e| e.dataset.as_str()).collect();
    datasets.sort_unstable();
    datasets.dedup();
    let mut written = Vec::new();
    for dataset in datasets {
        let mine: Vec<&SynthEpisode> = episodes.iter().filter(|e| e.dataset == dataset).collect();
        let dir = out.join(dataset).join(VERSION);
        std::fs::create_dir_all(&dir)?;
        let chunks: Vec<&[&SynthEpisode]> = mine.chunks(options.shard_size.max(1)).collect();
        for (index, chunk) in chunks.iter().enumerate() {
            let path = dir.join(format!("{dataset}-train.tfrecord-{index:05}-of-{:05}", chunks.len()));
            let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
            for (offset, episode) in chunk.iter().enumerate() {
                let seed = options.seed ^ ((index * options.shard_size + offset) as u64).wrapping_mul(0x9e37_79b9);
                write_record(&mut file, &encode_example(&episode_features(episode, options.frame_size, seed)))?;
            }
            file.flush()?;
        }
        let lengths: Vec<String> = chunks.iter().map(|c| c.len().to_string()).collect();
        std::fs::write(dir.join("dataset_info.json"), dataset_info(dataset, &lengths))?;
        std::fs::write(dir.join("features.json"), features_json(options.frame_size))?;
        written.push(dir);
    }
    Ok(written)
}

/// The flattened features of one episode: JPEG frames of a square moving over a plain
/// background, the instruction at step level, and the RLDS flags.
pub fn episode_features(episode: &SynthEpisode, (width, height): (u32, u32), seed: u64) -> FeatureMap {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let background = Rgb([rng.random(), rng.random(), rng.random()]);
    let square = Rgb([rng.random(), rng.random(), rng.random()]);
    let steps = episode.steps;
    let side = (width.min(height) / 4).max(1);
    let frames = (0..steps)
        .map(|t| {
            let progress = if steps > 1 { t as f32 / (steps - 1) as f32 } else { 0.0 };
            let x0 = ((width - side) as f32 * progress) as u32;
            let y0 = ((height - side) as f32 * (1.0 - progress)) as u32;
            let frame = RgbImage::from_fn(width, height, |x, y| {
                if (x0..x0 + side).contains(&x) && (y0..y0 + side).contains(&y) { square } else { background }
            });
            let mut jpeg = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
                .encode_image(&frame)
                .expect("encoding to memory cannot fail");
            jpeg
        })
        .collect();
    let flag = |f: fn(usize) -> bool| FeatureValue::Ints((0..steps).map(|t| i64::from(f(t))).collect());
    let last = steps.saturating_sub(1);
    let mut features = FeatureMap::new();
    features.insert("steps/observation/image".into(), FeatureValue::Bytes(frames));
    features.insert(
        "steps/language_instruction".into(),
        FeatureValue::Bytes(vec![episode.instruction.as_bytes().to_vec(); steps]),
    );
    features.insert("steps/is_first".into(), flag(|t| t == 0));
    features.insert("steps/is_last".into(), FeatureValue::Ints((0..steps).map(|t| i64::from(t == last)).collect()));
    features.insert("steps/is_terminal".into(), FeatureValue::Ints((0..steps).map(|t| i64::from(t == last)).collect()));
    features.insert("steps/action".into(), FeatureValue::Floats(vec![0.0; steps * 7]));
    features.insert("steps/reward".into(), FeatureValue::Floats((0..steps).map(|t| f32::from(t == last)).collect()));
    features
}

fn dataset_info(name: &str, shard_lengths: &[String]) -> String {
    let info = serde_json::json!({
        "name": name,
        "version": VERSION,
        "fileFormat": "tfrecord",
        "moduleName": "mmbt.synthetic",
        "description": "Synthetic RLDS episodes written by bt-data synth-rlds.",
        "splits": [{
            "name": "train",
            "numBytes": "0",
            "shardLengths": shard_lengths,
            "filepathTemplate": "{DATASET}-{SPLIT}.{FILEFORMAT}-{SHARD_X_OF_Y}",
        }],
    });
    serde_json::to_string_pretty(&info).expect("JSON values serialize")
}

fn features_json((width, height): (u32, u32)) -> String {
    let tensor = |shape: serde_json::Value, dtype: &str| {
        serde_json::json!({"pythonClassName": "tensorflow_datasets.core.features.tensor_feature.Tensor",
            "tensor": {"shape": shape, "dtype": dtype, "encoding": "none"}})
    };
    let features = serde_json::json!({
        "pythonClassName": "tensorflow_datasets.core.features.features_dict.FeaturesDict",
        "featuresDict": {"features": {"steps": {
            "pythonClassName": "tensorflow_datasets.core.features.dataset_feature.Dataset",
            "sequence": {"length": "-1", "feature": {
                "pythonClassName": "tensorflow_datasets.core.features.features_dict.FeaturesDict",
                "featuresDict": {"features": {
                    "observation": {
                        "pythonClassName": "tensorflow_datasets.core.features.features_dict.FeaturesDict",
                        "featuresDict": {"features": {"image": {
                            "pythonClassName": "tensorflow_datasets.core.features.image_feature.Image",
                            "image": {"shape": {"dimensions": [height.to_string(), width.to_string(), "3"]},
                                "dtype": "uint8", "encodingFormat": "jpeg"}}}}},
                    "language_instruction": {"pythonClassName": "tensorflow_datasets.core.features.text_feature.Text", "text": {}},
                    "is_first": tensor(serde_json::json!({}), "bool"),
                    "is_last": tensor(serde_json::json!({}), "bool"),
                    "is_terminal": tensor(serde_json::json!({}), "bool"),
                    "action": tensor(serde_json::json!({"dimensions": ["7"]}), "float32"),
                    "reward": tensor(serde_json::json!({}), "float32"),
                }}}}}}},
    });
    serde_json::to_string_pretty(&features).expect("JSON values serialize")
}

/// `n` episodes with distinct instructions drawn (with `seed`) from a teacher corpus, each in
/// the dataset its record came from (the version suffix dropped), with 5 to 150 steps; fewer when
/// the corpus has fewer distinct instructions.
pub fn corpus_episodes(corpus: &[crate::corpus::CorpusRecord], n: usize, seed: u64) -> Vec<SynthEpisode> {
    let mut seen = std::collections::HashSet::new();
    let mut distinct: Vec<&crate::corpus::CorpusRecord> =
        corpus.iter().filter(|r| seen.insert(crate::corpus::normalize_instruction(&r.instruction))).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rand::seq::SliceRandom::shuffle(distinct.as_mut_slice(), &mut rng);
    distinct
        .into_iter()
        .take(n)
        .map(|record| SynthEpisode {
            dataset: record.dataset.strip_suffix(&format!("_{VERSION}")).unwrap_or(&record.dataset).to_owned(),
            instruction: record.instruction.clone(),
            steps: rng.random_range(5..=150),
        })
        .collect()
}
