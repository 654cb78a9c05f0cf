//! `pccn-eval --checkpoint PATH` or `pccn-eval --config FILE`: score a trained model on a split
//! of its dataset.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, Parser};
use pccn::DeviceChoice;
use pccn::checkpoint::CheckpointStore;
use pccn::config::{FieldSetting, find_config};
use pccn::data::Split;
use pccn::eval::{EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::io::write_atomically;

const EXAMPLES: &str = "\
Examples:
  pccn-eval --config configs/demo.ron              the experiment's run folder, checkpoints/demo
  pccn-eval --config demo                          the same, by name (configs/demo.ron)
  pccn-eval --checkpoint checkpoints/demo          a run folder: its best checkpoint, else its latest
  pccn-eval --checkpoint checkpoints/demo/checkpoints/epoch-0028   one checkpoint
  pccn-eval --checkpoint checkpoints/demo --split val --json val.json
  pccn-eval --checkpoint checkpoints/demo --save-predictions predictions   PLY files, pictures
  pccn-eval --checkpoint checkpoints/demo --device wgpu            on a GPU";

#[derive(Parser)]
#[command(
    name = "pccn-eval",
    version,
    about = "Evaluate a PCCN checkpoint: mIoU, mAcc, per-class IoU and pointAcc; accuracy; EPE and outliers",
    override_usage = "pccn-eval --checkpoint <CHECKPOINT> [OPTIONS]\n       pccn-eval --config <CONFIG> [OPTIONS]",
    after_help = EXAMPLES
)]
struct Cli {
    /// A run folder (its best checkpoint, else its latest), a checkpoint folder, or a file inside
    /// one; default: the run folder of --config.
    #[arg(long, required_unless_present = "config")]
    checkpoint: Option<PathBuf>,
    /// The experiment file, or a name in configs/ (demo, small/s3dis); without --checkpoint, its
    /// run folder is evaluated. Default: the experiment saved with the checkpoint.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run on this device instead of the experiment's: flex, ndarray, wgpu, wgpu:N (the N-th adapter), cuda, cuda:N.
    #[arg(long)]
    device: Option<DeviceChoice>,
    /// Which part of the dataset.
    #[arg(long, value_enum, default_value_t = Split::Test)]
    split: Split,
    /// Override the dataset folder.
    #[arg(long)]
    data_root: Option<PathBuf>,
    /// Set any field of the experiment evaluated, PATH=VALUE with the value in RON:
    /// --set sampling.eval=Blocks(points:8192).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<FieldSetting>,
    /// Also write the numbers as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the predictions: per-point classes and labels (.npy) and coloured PLY files per
    /// cloud (plus bird's-eye-view PNGs for driving scenes); per-pair flow (.npy) and flow and
    /// overlay PNGs; per-shape classes (predictions.json).
    #[arg(long, value_name = "DIR")]
    save_predictions: Option<PathBuf>,
    /// Keep a segmentation network's batch norms instead of folding them into the layers
    /// before them (folding is the default: the same predictions, less work).
    #[arg(long)]
    keep_batch_norm: bool,
    /// With --save-predictions: also a `<cloud>.html` page per segmented cloud that shows its
    /// predicted and true classes in 3D in any browser.
    #[arg(long, requires = "save_predictions")]
    html: bool,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let overrides = Overrides { device: cli.device, data_root: cli.data_root, set: cli.set, ..Overrides::default() };
    let config = cli.config.as_deref().map(experiment_file).transpose()?;
    let checkpoint = match (cli.checkpoint, &config) {
        (Some(checkpoint), _) => checkpoint,
        (None, Some(config)) => {
            let run_dir = Experiment::load(config, &overrides)?.run_dir();
            if CheckpointStore::new(&run_dir).latest()?.is_none() {
                anyhow::bail!(
                    "{}: no checkpoint of {} yet; train it first: pccn-train --config {}",
                    run_dir.display(),
                    config.display(),
                    config.display()
                );
            }
            run_dir
        }
        (None, None) => anyhow::bail!("give --checkpoint PATH or --config FILE"),
    };
    let options = EvalOptions {
        config,
        overrides,
        split: cli.split,
        save_predictions: cli.save_predictions.clone(),
        keep_predictions: false,
        keep_batch_norm: cli.keep_batch_norm,
        html: cli.html,
    };
    let started = std::time::Instant::now();
    let evaluation = evaluate_checkpoint(&checkpoint, &options)?;
    let seconds = started.elapsed().as_secs_f64();
    println!(
        "{} ({}) on {:?}: {} examples, device {}, {} parameters ({:.2} MB)",
        evaluation.checkpoint,
        evaluation.experiment,
        evaluation.split,
        evaluation.examples,
        evaluation.device,
        evaluation.parameters,
        evaluation.megabytes
    );
    print!("{}", evaluation.table());
    let peak = pccn::memory::peak_resident_bytes().map_or(String::new(), |b| format!(", peak memory {:.0} MB", b as f64 / 1e6));
    println!("evaluated in {seconds:.1} s{peak}");
    if let Some(path) = &cli.json {
        let text = serde_json::to_string_pretty(&evaluation)?;
        write_atomically(path, text.as_bytes())?;
    }
    if let Some(dir) = &cli.save_predictions {
        println!("predictions written to {}", dir.display());
    }
    Ok(())
}

/// The experiment file `name` means (a bare name is looked up in configs/), saying which when
/// it is not `name` itself.
fn experiment_file(name: &Path) -> anyhow::Result<PathBuf> {
    let path = find_config(name)?;
    if path != name {
        eprintln!("using {}", path.display());
    }
    Ok(path)
}

fn main() -> ExitCode {
    pccn::memory::retain_freed_memory();
    if std::env::args_os().len() <= 1 {
        eprintln!("{}\n\n{EXAMPLES}\n\nEvery option: pccn-eval --help", Cli::command().render_usage());
        return ExitCode::from(2);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("pccn-eval: {err:#}");
            ExitCode::FAILURE
        }
    }
}
