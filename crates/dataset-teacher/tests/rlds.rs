//! RLDS reading against synthetic TFDS directories written here, a corrupted shard included.

use dataset_teacher::build::Plan;
use dataset_teacher::frames::{KeyFrames, ThumbnailEmbedder};
use dataset_teacher::rlds::synth::{SynthEpisode, SynthOptions, write_datasets};
use dataset_teacher::rlds::{Episode, KeyTable, TfdsDataset};

fn episodes(steps: &[usize]) -> Vec<SynthEpisode> {
    steps
        .iter()
        .enumerate()
        .map(|(i, &steps)| SynthEpisode {
            dataset: "toy_dataset".into(),
            instruction: format!("pick up block {i}"),
            steps,
        })
        .collect()
}

#[test]
fn synthetic_episodes_read_back_with_instructions_frames_and_global_indices() {
    let dir = tempfile::tempdir().unwrap();
    let options = SynthOptions { shard_size: 2, ..SynthOptions::default() };
    let written = write_datasets(dir.path(), &episodes(&[3, 12, 95]), &options).unwrap();
    assert_eq!(written, [dir.path().join("toy_dataset/0.1.0")]);
    let dataset = TfdsDataset::open(&written[0]).unwrap();
    assert_eq!(dataset.id(), "toy_dataset_0.1.0");
    assert_eq!(dataset.shards.len(), 2);
    assert_eq!(dataset.image_features, ["steps/observation/image"]);
    let keys = KeyTable::embedded();
    let read: Vec<(usize, Episode)> = dataset
        .records()
        .map(|r| {
            let (at, bytes) = r.unwrap();
            (at.index, Episode::from_record(&bytes, keys.lookup(&dataset.name)).unwrap())
        })
        .collect();
    assert_eq!(read.iter().map(|(i, _)| *i).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(read[1].1.instruction, "pick up block 1");
    assert_eq!(read[2].1.len(), 95);
    assert_eq!(read[2].1.frame(0).unwrap().dimensions(), (64, 48));

    // 95 steps: 10 candidates, nine kept by K-center greedy; 3 steps: nine uniform indices.
    let selected = KeyFrames::select(&read[2].1, &ThumbnailEmbedder).unwrap();
    assert_eq!(selected.indices.len(), 9);
    assert!(selected.indices.windows(2).all(|w| w[0] < w[1]) && selected.indices.iter().all(|i| i % 10 == 0));
    let short = KeyFrames::select(&read[0].1, &ThumbnailEmbedder).unwrap();
    assert_eq!(short.indices, [0, 0, 0, 1, 1, 1, 2, 2, 2]);
    let sheet = image::load_from_memory(&short.contact_sheet_jpeg()).unwrap();
    assert_eq!((sheet.width(), sheet.height()), (960, 720));
}

#[test]
fn a_corrupted_record_is_reported_by_file_and_record_and_the_rest_still_load() {
    let dir = tempfile::tempdir().unwrap();
    let options = SynthOptions { shard_size: 3, ..SynthOptions::default() };
    let written = write_datasets(dir.path(), &episodes(&[4, 5, 6, 7, 8]), &options).unwrap();
    let shard = written[0].join("toy_dataset-train.tfrecord-00000-of-00002");
    let mut bytes = std::fs::read(&shard).unwrap();
    // The first record's length field says where the second starts; damage a byte of its data.
    let first_length = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let second = 16 + first_length;
    bytes[second + 40] ^= 0x55;
    std::fs::write(&shard, bytes).unwrap();

    let plan = Plan::scan(dir.path(), &KeyTable::embedded(), 25).unwrap();
    let kept: Vec<&str> = plan.episodes.iter().map(|e| e.episode.as_str()).collect();
    // Record 1 is lost; its length was intact, so record 2 and the next shard still load.
    assert_eq!(kept, ["episode_000", "episode_002", "episode_003", "episode_004"]);
    assert_eq!(plan.skipped.len(), 1);
    assert_eq!(plan.skipped[0].reason, format!("{}: record 1 (byte {second}): data CRC mismatch", shard.display()));
}
