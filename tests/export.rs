//! `pccn-export`: a checkpoint's network as safetensors, with names and shapes that say what
//! each tensor is, read back by pccn as a checkpoint that predicts the same; damaged files are
//! errors naming them.

mod common;

use std::path::Path;
use std::process::Command;

use common::{temp_dir, tiny_experiment};
use pccn::checkpoint::Checkpoint;
use pccn::data::Split;
use pccn::eval::{EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{TrainOptions, train};

fn predictions(checkpoint: &Path) -> Vec<Vec<u32>> {
    let options = EvalOptions { split: Split::Test, keep_predictions: true, ..EvalOptions::default() };
    let evaluation = evaluate_checkpoint(checkpoint, &options).unwrap();
    evaluation.segmentation_predictions().unwrap().iter().map(|(_, p)| p.clone()).collect()
}

#[test]
fn an_exported_network_predicts_what_its_checkpoint_predicts() {
    let dir = temp_dir("export");
    let config = tiny_experiment(&dir, 2, 0.01);
    {
        let _training = common::training_lock();
        train(&Experiment::load(&config, &Overrides::default()).unwrap(), &TrainOptions { quiet: true, ..TrainOptions::default() })
            .unwrap();
    }
    let file = dir.join("tiny.safetensors");
    let out = Command::new(env!("CARGO_BIN_EXE_pccn-export"))
        .args(["--checkpoint", dir.join("run").to_str().unwrap(), "--output", file.to_str().unwrap(), "--list"])
        .output()
        .unwrap();
    let listed = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Named by their place in the network, with burn's shapes: a kernel MLP's first layer maps
    // the 3 coordinates of a relative position to its 8 hidden units.
    for line in [
        "Indoor.blocks.0.conv.kernel.layers.0.weight [3, 8]",
        "Indoor.blocks.0.norm.running_mean [8]",
        "Indoor.blocks.0.norm.running_var [8]",
        "Indoor.head.weight [",
    ] {
        assert!(listed.contains(line), "{line} not in:\n{listed}");
    }
    let table = pccn::checkpoint::tensor_table(&file).unwrap();
    assert!(listed.contains(&format!("{} tensors", table.len())), "{listed}");

    // Read back as a checkpoint: the same predictions on every test point, and the state.
    assert_eq!(predictions(&file), predictions(&dir.join("run")));
    let exported = Checkpoint::open(&file).unwrap();
    let original = Checkpoint::open(&dir.join("run")).unwrap();
    assert_eq!((exported.state.epoch, exported.state.step), (original.state.epoch, original.state.step));
    assert!(exported.state.experiment.contains("name: \"tiny\""));
    // Weights only: resuming from it is refused, naming the file.
    let error = exported.verify().unwrap_err().to_string();
    assert!(error.contains("tiny.safetensors") && error.contains("optimizer"), "{error}");

    // Damaged copies are errors naming the file, whatever the header claims.
    let bytes = std::fs::read(&file).unwrap();
    let damaged = dir.join("damaged.safetensors");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", vec![]),
        ("cut inside the length", bytes[..5].to_vec()),
        ("cut inside the header", bytes[..40].to_vec()),
        ("a header longer than the file", [&u64::MAX.to_le_bytes()[..], &bytes[8..]].concat()),
        ("a header that is not JSON", [&8u64.to_le_bytes()[..], b"not json", &bytes[16..]].concat()),
        ("no pccn metadata", [&2u64.to_le_bytes()[..], b"{}"].concat()),
        ("cut inside the tensors", bytes[..bytes.len() - 100].to_vec()),
    ];
    for (what, content) in cases {
        std::fs::write(&damaged, content).unwrap();
        let opened = Checkpoint::open(&damaged);
        let error = match opened {
            Err(e) => e.to_string(),
            Ok(_) => {
                let options = EvalOptions { split: Split::Test, ..EvalOptions::default() };
                evaluate_checkpoint(&damaged, &options).map(|_| ()).unwrap_err().to_string()
            }
        };
        assert!(error.contains("damaged.safetensors"), "{what}: {error}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
