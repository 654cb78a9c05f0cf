//! `pccn-predict --checkpoint PATH --input FILE_OR_DIR...`: run a trained network on your own
//! point files (PLY, LAS/LAZ, XYZ/TXT/CSV, .npy, KITTI .bin).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, ValueEnum};
use pccn::DeviceChoice;
use pccn::config::FieldSetting;
use pccn::experiment::Overrides;
use pccn::io::{PointFormat, ReadOptions, write_atomically};
use pccn::predict::{PredictOptions, PredictReport, predict_files};

const EXAMPLES: &str = "\
Examples:
  pccn-predict --checkpoint checkpoints/demo --input scan.ply              writes predictions/scan.pred.ply
  pccn-predict --checkpoint checkpoints/driving --input scans/ --output labelled/
  pccn-predict --checkpoint checkpoints/s3dis --input room.las              also writes room.pred.las
  pccn-predict --checkpoint RUN --input cloud.npy --columns x,y,z,red,green,blue
  pccn-predict --checkpoint checkpoints/modelnet40 --input chair.ply        prints the top 5 classes
  pccn-predict --checkpoint checkpoints/flow --input frame0.ply frame1.ply   writes frame0.flow.ply (fx fy fz) and pictures";

/// A format named on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum FormatArg {
    Ply,
    Las,
    Text,
    Npy,
    Bin,
}

#[derive(Parser)]
#[command(name = "pccn-predict", version, about = "Label (or classify) your own point files with a trained network", after_help = EXAMPLES)]
struct Cli {
    /// A run folder (its best checkpoint, else its latest), a checkpoint folder, or a file in one.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Point files, or folders of them (.ply .las .laz .xyz .txt .csv .pts .npy .bin).
    #[arg(long, required = true, num_args = 1..)]
    input: Vec<PathBuf>,
    /// Where <stem>.pred.ply (and <stem>.pred.las for LAS input) are written.
    #[arg(long, default_value = "predictions")]
    output: PathBuf,
    /// Run on this device instead of the experiment's: flex, ndarray, wgpu, wgpu:N (the N-th adapter), cuda, cuda:N.
    #[arg(long)]
    device: Option<DeviceChoice>,
    /// Read every input as this format, whatever its extension.
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Column names of .npy arrays and header-less text files, e.g. x,y,z,intensity.
    #[arg(long, value_delimiter = ',')]
    columns: Option<Vec<String>>,
    /// Per file: points per predicted class (or the top classes) and the time taken, as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Change the checkpoint's experiment, PATH=VALUE with the value in RON; above all how a
    /// large cloud is run: --set sampling.eval=Blocks(points:65536) (tiles of the x-y plane,
    /// each run with its surroundings up to that many points; the file is never held whole)
    /// instead of the whole cloud at once.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<FieldSetting>,
    /// Classes listed per shape by a classifier.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Keep a segmentation network's batch norms instead of folding them into the layers
    /// before them (folding is the default: the same predictions, less work).
    #[arg(long)]
    keep_batch_norm: bool,
    /// Also write `<stem>.html` per segmented file: a page that shows the cloud in 3D coloured by
    /// its predicted classes (pccn-view writes such pages from any prediction file).
    #[arg(long)]
    html: bool,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let format = cli.format.map(|f| match f {
        FormatArg::Ply => PointFormat::Ply,
        FormatArg::Las => PointFormat::Las,
        FormatArg::Text => PointFormat::Text,
        FormatArg::Npy => PointFormat::Npy,
        FormatArg::Bin => PointFormat::KittiBin,
    });
    let options = PredictOptions {
        checkpoint: cli.checkpoint,
        inputs: cli.input,
        output: cli.output,
        overrides: Overrides { device: cli.device, set: cli.set, ..Overrides::default() },
        read: ReadOptions { format, columns: cli.columns },
        top: cli.top,
        quiet: cli.quiet,
        keep_batch_norm: cli.keep_batch_norm,
        html: cli.html,
    };
    let started = std::time::Instant::now();
    let report = predict_files(&options)?;
    print_report(&report);
    let peak = pccn::memory::peak_resident_bytes().map_or(String::new(), |b| format!(", peak memory {:.0} MB", b as f64 / 1e6));
    println!("{} file(s) in {:.1} s{peak}", report.files.len(), started.elapsed().as_secs_f64());
    if let Some(path) = &cli.json {
        write_atomically(path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    Ok(())
}

fn print_report(report: &PredictReport) {
    println!("{} ({}), trained on {}", report.checkpoint, report.experiment, report.features);
    for file in &report.files {
        if let Some(mean) = file.mean_flow {
            println!(
                "{}: {} points, mean flow {:.3} m, in {:.2} s -> {}",
                file.input,
                file.points,
                mean,
                file.seconds,
                file.outputs.join(", ")
            );
        } else if file.top.is_empty() {
            let classes: Vec<String> = file.classes.iter().map(|(name, n)| format!("{name} {n}")).collect();
            println!("{}: {} points in {:.2} s -> {}", file.input, file.points, file.seconds, file.outputs.join(", "));
            println!("  {}", classes.join(", "));
        } else {
            println!("{}: {} ({:.1}%)", file.input, file.top[0].class, 100.0 * file.top[0].score);
            for score in &file.top {
                println!("  {:<16} {:.4}", score.class, score.score);
            }
        }
    }
}

fn main() -> ExitCode {
    pccn::memory::retain_freed_memory();
    if std::env::args_os().len() <= 1 {
        eprintln!("{}\n\n{EXAMPLES}\n\nEvery option: pccn-predict --help", Cli::command().render_usage());
        return ExitCode::from(2);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("pccn-predict: {err:#}");
            ExitCode::FAILURE
        }
    }
}
