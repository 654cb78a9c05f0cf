//! `pccn-export --checkpoint PATH --output model.safetensors`: a checkpoint's network as a
//! safetensors file other tools read, with the experiment and training state as metadata.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

const EXAMPLES: &str = "\
Examples:
  pccn-export --checkpoint checkpoints/demo --output demo.safetensors   the run's best checkpoint
  pccn-eval --checkpoint demo.safetensors                               scored back by pccn";

#[derive(Parser)]
#[command(name = "pccn-export", version, about = "Write a PCCN checkpoint's network as safetensors", after_help = EXAMPLES)]
struct Cli {
    /// A run folder (its best checkpoint, else its latest), a checkpoint folder, or a file inside one.
    #[arg(long)]
    checkpoint: PathBuf,
    /// The safetensors file to write.
    #[arg(long)]
    output: PathBuf,
    /// Also list every tensor with its shape.
    #[arg(long)]
    list: bool,
}

fn main() -> ExitCode {
    pccn::memory::retain_freed_memory();
    let cli = Cli::parse();
    match pccn::export::export_checkpoint(&cli.checkpoint, &cli.output) {
        Ok(summary) => {
            if cli.list {
                for (name, shape) in &summary.tensors {
                    println!("{name} {shape:?}");
                }
            }
            println!(
                "wrote {} ({}, {} tensors) from {}",
                cli.output.display(),
                summary.network,
                summary.tensors.len(),
                summary.checkpoint.display()
            );
            ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("pccn-export: {err}");
            ExitCode::FAILURE
        }
    }
}
