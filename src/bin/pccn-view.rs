//! `pccn-view FILE... [--output page.html]`: one self-contained HTML page that shows point files
//! in 3D, coloured by their predicted class (a `class` field, as `pccn-predict` writes), their
//! true class (a `label` field), right / wrong, their colours or any other field, with a legend
//! that toggles each class. The page needs no network and no program besides a browser.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use pccn::io::{PointChunks, ReadOptions, write_atomically};
use pccn::viz::{ViewerCloud, ViewerPage, class_palette};

const EXAMPLES: &str = "\
Examples:
  pccn-view predictions/scan.pred.ply                          writes predictions/scan.pred.html
  pccn-view a.pred.ply b.pred.ply --output both.html           one page, a chooser between the clouds
  pccn-view scan.pred.ply --checkpoint checkpoints/driving     the run's class names and colours
  pccn-view frame0.flow.ply --second frame1.ply                the first frame moved by its flow, over the second";

#[derive(Parser)]
#[command(name = "pccn-view", version, about = "Write a self-contained HTML page that shows point files in 3D", after_help = EXAMPLES)]
struct Cli {
    /// Point files (PLY, LAS/LAZ, XYZ/TXT/CSV, .npy, KITTI .bin).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// The page written; default: the first file's name with `.html`.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Take the class names and colours from this run (or checkpoint) instead of `class N`.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Class names, in label order, comma-separated (instead of --checkpoint).
    #[arg(long, value_delimiter = ',')]
    classes: Vec<String>,
    /// The second frame of a flow file (`fx fy fz` fields): drawn beside the moved first frame.
    #[arg(long)]
    second: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pccn-view: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut clouds = Vec::new();
    for path in cli.files.iter().chain(&cli.second) {
        anyhow::ensure!(path.is_file(), "{}: no such file", path.display());
    }
    // Read in chunks: only the points the page draws are kept, so a file larger than memory
    // can be viewed.
    for path in &cli.files {
        let chunks = PointChunks::open(path, &ReadOptions::default())?;
        clouds.push(ViewerCloud::from_chunks(&file_name(path), &chunks)?);
    }
    if let Some(second) = &cli.second {
        let chunks = PointChunks::open(second, &ReadOptions::default())?;
        clouds[0].second = Some(ViewerCloud::from_chunks(&file_name(second), &chunks)?.positions);
    }
    let most = clouds.iter().flat_map(ViewerCloud::classes).filter(|&c| c < 255).max();
    let (class_names, colours) = match (&cli.checkpoint, cli.classes.is_empty()) {
        (Some(checkpoint), _) => {
            let run = pccn::eval::TrainedRun::open(checkpoint, None, &pccn::experiment::Overrides::default())?;
            let style = run.experiment.spec().dataset.picture_style();
            let names = run.class_names();
            let colours = (0..names.len() as u32).map(|c| style.colour(c)).collect();
            (names, colours)
        }
        (None, false) => (cli.classes.clone(), (0..cli.classes.len() as u32).map(class_palette).collect()),
        (None, true) => {
            let count = most.map_or(0, |m| m + 1);
            ((0..count).map(|c| format!("class {c}")).collect(), (0..count).map(class_palette).collect())
        }
    };
    let output = cli.output.clone().unwrap_or_else(|| cli.files[0].with_extension("html"));
    let title = cli.files.iter().map(|f| file_name(f)).collect::<Vec<_>>().join(", ");
    let page = ViewerPage { title, class_names, colours, clouds };
    write_atomically(&output, page.html().as_bytes())?;
    println!("{}: {} cloud(s) -> {}", cli.files[0].display(), page.clouds.len(), output.display());
    Ok(())
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}
