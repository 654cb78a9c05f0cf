//! `pccn-train --config FILE`: train the experiment a RON file describes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{CommandFactory, Parser};
use pccn::DeviceChoice;
use pccn::config::{FieldSetting, find_config};
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{Interrupt, TrainOptions, TrainOutcome, signal_name, train};

const EXAMPLES: &str = "\
Examples:
  pccn-train --config configs/demo.ron             train the demo (generated rooms, no download)
  pccn-train --config s3dis                        a paper experiment by name: configs/s3dis.ron
  pccn-train --config small/s3dis                  its small variant on ../shared/data
  pccn-train --config s3dis --dry-run              check it and show what it would load
  pccn-train --config configs/demo.ron --steps 50  stop after 50 steps, with a checkpoint
  pccn-train --config configs/demo.ron --resume    continue the run in checkpoints/demo
  pccn-train --config configs/demo.ron --output checkpoints/demo-2   a second run
  pccn-train --config s3dis --devices cuda:0,cuda:1   data-parallel on two GPUs
Then evaluate:
  pccn-eval --config configs/demo.ron              the experiment's run (checkpoints/demo)
  pccn-eval --checkpoint checkpoints/demo          the same, by run folder";

#[derive(Parser)]
#[command(name = "pccn-train", version, about = "Train a PCCN experiment", after_help = EXAMPLES)]
struct Cli {
    /// The experiment file (RON), or a name in configs/: configs/demo.ron, demo, small/s3dis.
    #[arg(long)]
    config: PathBuf,
    /// Override the device: flex, ndarray, wgpu, wgpu:N (the N-th adapter), cuda, cuda:N.
    #[arg(long)]
    device: Option<DeviceChoice>,
    /// Train data-parallel on these devices, comma-separated (`flex,flex`, `cuda:0,cuda:1`):
    /// each batch is split between them and the gradients summed on the first.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    devices: Option<Vec<DeviceChoice>>,
    /// Override the number of epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Override the run folder (default: checkpoints/<name>).
    #[arg(long)]
    output: Option<PathBuf>,
    /// Override the dataset folder.
    #[arg(long)]
    data_root: Option<PathBuf>,
    /// Set any field of the experiment, PATH=VALUE with the value in RON:
    /// --set training.learning_rate=0.002 --set neighbors=Knn(k:16). Recorded in the run's
    /// experiment.ron.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<FieldSetting>,
    /// Continue a run: from the latest checkpoint of the run folder, or from the checkpoint given.
    #[arg(long, value_name = "CHECKPOINT", num_args = 0..=1)]
    resume: Option<Option<PathBuf>>,
    /// Stop after this many optimiser steps in all, writing a checkpoint there (even inside an
    /// epoch; `--resume` continues from it).
    #[arg(long)]
    steps: Option<usize>,
    /// Check the experiment and print what it would load, then stop.
    #[arg(long)]
    dry_run: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let overrides = Overrides {
        device: cli.device,
        devices: cli.devices,
        epochs: cli.epochs,
        output: cli.output,
        data_root: cli.data_root,
        set: cli.set,
    };
    let file = experiment_file(&cli.config)?;
    if cli.dry_run {
        // The network's size first: it needs no data, so it is shown even when the data is missing.
        let without_data = Experiment::load_without_data(&file, &overrides)?;
        let name = without_data.spec().model.name();
        match pccn::experiment::experiment_model_size(&without_data, &burn::tensor::Device::flex()) {
            Ok((parameters, megabytes)) => println!("network: {name}, {parameters} parameters ({megabytes:.2} MB as f32)"),
            Err(why) => println!("network: {name}, size unknown before its data is read ({why})"),
        }
        let experiment = Experiment::load(&file, &overrides)?;
        if !experiment.bases().is_empty() {
            let bases: Vec<String> = experiment.bases().iter().map(|b| b.display().to_string()).collect();
            print!("{} starts from {}; in full:\n{}", file.display(), bases.join(", then "), experiment.to_ron());
        }
        print!("{}", pccn::experiment::describe_dataset(&experiment)?);
        return Ok(ExitCode::SUCCESS);
    }
    let experiment = Experiment::load(&file, &overrides)?;
    // Ctrl-C or SIGTERM: finish the step, write a checkpoint, exit with 128 + the signal.
    let interrupt = Interrupt::on_termination_signals().context("could not install the SIGINT / SIGTERM handlers")?;
    let summary =
        train(&experiment, &TrainOptions { resume: cli.resume, quiet: cli.quiet, max_steps: cli.steps, interrupt: Some(interrupt) })?;
    if let TrainOutcome::Interrupted { signal, step, checkpoint } = &summary.outcome {
        eprintln!(
            "pccn-train: {} received; stopped after step {step} with checkpoint {}. Continue with the same command and --resume.",
            signal_name(*signal),
            checkpoint.display()
        );
        return Ok(ExitCode::from((128 + signal) as u8));
    }
    if let TrainOutcome::AlreadyFinished { .. } = summary.outcome {
        let run = summary.run_dir.display();
        let epochs = match summary.history.last().map_or(0, |r| r.epoch) {
            1 => "1 epoch".to_string(),
            n => format!("{n} epochs"),
        };
        let best = summary.best.map_or(String::new(), |b| format!("; best {} {:.4} at epoch {}", b.metric, b.value, b.epoch));
        println!(
            "{run} already holds a finished run of this experiment ({epochs}{best}). Nothing to train: \
             evaluate it with pccn-eval --checkpoint {run}, or train again with --output DIR."
        );
        return Ok(ExitCode::SUCCESS);
    }
    let peak = pccn::memory::peak_resident_bytes().map_or(String::new(), |b| format!("; peak memory {:.0} MB", b as f64 / 1e6));
    match &summary.best {
        Some(best) => println!(
            "done: best {} = {:.4} at epoch {} ({}); run folder {}{peak}",
            best.metric,
            best.value,
            best.epoch,
            best.checkpoint,
            summary.run_dir.display()
        ),
        None => println!("done; run folder {}{peak}", summary.run_dir.display()),
    }
    Ok(ExitCode::SUCCESS)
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
        eprintln!("{}\n\n{EXAMPLES}\n\nEvery option: pccn-train --help", Cli::command().render_usage());
        return ExitCode::from(2);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("pccn-train: {err:#}");
            ExitCode::FAILURE
        }
    }
}
