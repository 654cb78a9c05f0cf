//! `pccn-bench`: look inside pccn. One subcommand per measurement, one JSON line per run.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use pccn::DeviceChoice;
use pccn::bench::{
    ConvPath, DumpModel, InferBench, KnnBench, LayerBench, NetworkBench, NetworkDump, S3disParseBench, SynthBench, SynthDataset,
    TrainStepBench, run_infer_bench, run_knn_bench, run_layer_bench, run_network_bench, run_network_dump, run_s3dis_parse_bench,
    run_synth_bench, run_train_step_bench,
};
use pccn::nn::{HostKernel, KernelActivation, KernelForm};

#[derive(Parser)]
#[command(name = "pccn-bench", version, about = "Measure pccn's neighbour search and layers, write synthetic datasets")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the search structure over a velodyne scan and find every point's K nearest neighbours.
    Knn {
        /// A `.bin` scan: float32 x, y, z, intensity per point.
        #[arg(long)]
        input: PathBuf,
        /// Neighbours per point.
        #[arg(long, default_value_t = 50)]
        k: usize,
        /// Timed repetitions after one warm-up.
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Device the neighbour table is uploaded to.
        #[arg(long, default_value_t = DeviceChoice::FLEX)]
        device: DeviceChoice,
        /// Write the [n, k] neighbour indices as DIR/neighbors.npy.
        #[arg(long, value_name = "DIR")]
        dump: Option<PathBuf>,
        /// Sort the scan into Morton order before building the tree (timed as part of it).
        #[arg(long)]
        reorder: bool,
    },
    /// Forward and backward of one continuous convolution on a random cloud; with --dump, a
    /// record of one evaluation that another framework can recompute.
    Layer(LayerArgs),
    /// The baseline's 8-layer network over a real scan, neighbour search included.
    Infer {
        /// A `.bin` scan: float32 x, y, z, intensity per point (the four input features).
        #[arg(long)]
        frame: PathBuf,
        /// K nearest neighbours per point.
        #[arg(long, default_value_t = 50)]
        neighbors: usize,
        /// Hidden features.
        #[arg(long, default_value_t = 32)]
        channels: usize,
        /// Convolution layers.
        #[arg(long, default_value_t = 8)]
        layers: usize,
        /// Hidden width of every kernel MLP.
        #[arg(long, default_value_t = 32)]
        kernel_hidden: usize,
        /// Timed repetitions after one warm-up.
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Keep the batch norms instead of folding them into the convolutions.
        #[arg(long)]
        no_fold: bool,
        /// Keep the scan's own point order instead of sorting it into Morton order first.
        #[arg(long)]
        no_reorder: bool,
        /// The fused kernel or the plain-tensor-op reference.
        #[arg(long, value_enum, default_value_t = ConvPath::Fused)]
        path: ConvPath,
        /// The host kernel of the fused path (flex, ndarray); one this CPU lacks is an error.
        #[arg(long, value_enum, default_value_t = HostKernel::Auto)]
        kernel: HostKernel,
        /// Seed of the weights.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where to run.
        #[arg(long, default_value_t = DeviceChoice::FLEX)]
        device: DeviceChoice,
    },
    /// An experiment file's segmentation network over a real scan, its batch norms kept and
    /// folded, timed in the same run (its dataset need not be here; the weights are fresh).
    /// With --dump DIR --model NAME instead: one small network of the paper's kind, evaluated as
    /// it evaluates (batch norm kept and folded) and as it trains (with every gradient), written
    /// with a manifest (network.json) from which another framework can rebuild it.
    Network {
        /// The experiment file, e.g. configs/driving.ron.
        #[arg(long, required_unless_present = "model")]
        config: Option<PathBuf>,
        /// A `.bin` scan: float32 x, y, z, intensity per point, cut by the experiment's crop.
        #[arg(long, required_unless_present = "model")]
        frame: Option<PathBuf>,
        /// Timed repetitions of each variant, interleaved, after one warm-up of each.
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Sort the scan into Morton order first (pccn-eval keeps the file's order).
        #[arg(long)]
        reorder: bool,
        /// Dump this network instead of timing an experiment's.
        #[arg(long, value_enum, requires = "dump", conflicts_with_all = ["config", "frame"])]
        model: Option<DumpModel>,
        /// The folder the dump is written into (with --model).
        #[arg(long, value_name = "DIR", requires = "model")]
        dump: Option<PathBuf>,
        /// Clouds in the dumped batch.
        #[arg(long, default_value_t = 2)]
        clouds: usize,
        /// Points per dumped cloud.
        #[arg(long, default_value_t = 400)]
        points: usize,
        /// K nearest neighbours in the dump.
        #[arg(long, default_value_t = 16)]
        neighbors: usize,
        /// Continuous convolution layers of the dumped network.
        #[arg(long, default_value_t = 3)]
        layers: usize,
        /// Hidden features of the dumped network (its widest layers have twice as many).
        #[arg(long, default_value_t = 16)]
        width: usize,
        /// Hidden units of the dumped network's kernel MLPs.
        #[arg(long, default_value_t = 16)]
        kernel_hidden: usize,
        /// The host kernel of the fused path (flex, ndarray); one this CPU lacks is an error.
        #[arg(long, value_enum, default_value_t = HostKernel::Auto)]
        kernel: HostKernel,
        /// Seed of the weights (and of the dump's clouds).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where to run.
        #[arg(long, default_value_t = DeviceChoice::FLEX)]
        device: DeviceChoice,
    },
    /// One Adam step (forward, cross entropy, backward, update) of the 8-layer network.
    TrainStep {
        /// Points in the cloud (uniform in a 10 m cube).
        #[arg(long, default_value_t = 16384)]
        points: usize,
        /// K nearest neighbours per point.
        #[arg(long, default_value_t = 32)]
        neighbors: usize,
        /// Input and hidden features.
        #[arg(long, default_value_t = 32)]
        channels: usize,
        /// Convolution layers.
        #[arg(long, default_value_t = 8)]
        layers: usize,
        /// Hidden width of every kernel MLP.
        #[arg(long, default_value_t = 32)]
        kernel_hidden: usize,
        /// Timed steps after one warm-up.
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// The fused kernel or the plain-tensor-op reference.
        #[arg(long, value_enum, default_value_t = ConvPath::Fused)]
        path: ConvPath,
        /// The host kernel of the fused path (flex, ndarray); one this CPU lacks is an error.
        #[arg(long, value_enum, default_value_t = HostKernel::Auto)]
        kernel: HostKernel,
        /// Seed of the cloud, features, labels and weights.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where to run.
        #[arg(long, default_value_t = DeviceChoice::FLEX)]
        device: DeviceChoice,
        /// Sort the cloud into Morton order before the search (timed with it), as the training
        /// data path orders every drawn example.
        #[arg(long)]
        reorder: bool,
    },
    /// Write a synthetic dataset at full size in the original on-disk layout of S3DIS,
    /// SemanticKITTI, KITTI tracking or ModelNet40, or aerial LAS tiles of any size, for testing
    /// and timing the readers, the experiments and pccn-predict without the real data.
    Synth {
        /// The layout: S3DIS rooms of annotated text files (OUT/Stanford3dDataset_v1.2_Aligned_Version),
        /// SemanticKITTI scans and labels (OUT/sequences), KITTI tracking sweeps, oxts, tracklets
        /// and calibration (OUT/training), ModelNet40 meshes (OUT/ModelNet40), or aerial LAS
        /// tiles (OUT/tile_000.las, ...).
        #[arg(long, value_enum)]
        dataset: SynthDataset,
        /// A new or empty folder (a folder holding anything is refused).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// semantic-kitti: scans in all, spread over the sequences; s3dis: rooms; kitti-tracking:
        /// frames per sequence; modelnet40: meshes per class in each of train and test;
        /// aerial-las: tiles.
        #[arg(long)]
        clouds: usize,
        /// Points per cloud [default: about 120,000 per scan or sweep; per room drawn in 0.5-2
        /// million]; modelnet40: vertices per mesh [default: drawn in 300-10,000]; aerial-las:
        /// points per tile [default: 10,000,000].
        #[arg(long)]
        points: Option<usize>,
        /// Seed of everything generated.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// semantic-kitti: the sequences the scans are spread over, evenly, in this order
        /// [default: 00-10]; kitti-tracking: the four-digit sequences written [default:
        /// 0000-0020].
        #[arg(long, value_delimiter = ',')]
        sequences: Option<Vec<String>>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Parse one S3DIS annotation file (`x y z r g b` lines) on one thread: MB/s.
    S3disParse {
        /// The annotation file, e.g. `Area_1/office_1/Annotations/wall_1.txt`.
        #[arg(long)]
        input: PathBuf,
        /// Timed repetitions after one warm-up.
        #[arg(long, default_value_t = 3)]
        reps: usize,
    },
}

/// The options of `pccn-bench layer`.
#[derive(clap::Args)]
struct LayerArgs {
    /// Points in the cloud (uniform in a 10 m cube).
    #[arg(long, default_value_t = 16384)]
    points: usize,
    /// K nearest neighbours per point (with --radius: the most kept within it).
    #[arg(long, default_value_t = 32)]
    neighbors: usize,
    /// Input and output features.
    #[arg(long, default_value_t = 32)]
    channels: usize,
    /// Hidden width of the kernel MLP.
    #[arg(long, default_value_t = 32)]
    kernel_hidden: usize,
    /// Hidden layers of the kernel MLP (the fused path runs 1; more take the reference ops).
    #[arg(long, default_value_t = 1)]
    kernel_layers: usize,
    /// The kernel MLP's non-linearity.
    #[arg(long, value_enum, default_value_t = KernelActivation::Relu)]
    activation: KernelActivation,
    /// Separable (fused) or full kernel (`g: R^3 -> R^{f x o}`, always the reference ops).
    #[arg(long, value_enum, default_value_t = KernelForm::Separable)]
    form: KernelForm,
    /// Divide each sum by the number of real neighbours (1/|S_i|).
    #[arg(long)]
    normalize: bool,
    /// A learned output bias.
    #[arg(long)]
    bias: bool,
    /// Support points within this radius (metres), at most --neighbors of them, instead of
    /// the K nearest: rows with fewer are padded.
    #[arg(long)]
    radius: Option<f32>,
    /// Query points per cloud drawn apart from the support points [default: the support
    /// points themselves].
    #[arg(long, value_name = "N")]
    queries: Option<usize>,
    /// A second cloud of N points batched beside the first (fewer than --neighbors pads
    /// its KNN rows).
    #[arg(long, value_name = "N", default_value_t = 0)]
    second_cloud: usize,
    /// Give the fused kernel one weight per slot (a mask of ones) even where every slot is
    /// real, instead of one per row.
    #[arg(long)]
    slot_weights: bool,
    /// Timed repetitions after one warm-up.
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Seed of the cloud, features and weights.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where to run.
    #[arg(long, default_value_t = DeviceChoice::FLEX)]
    device: DeviceChoice,
    /// The fused kernel or the plain-tensor-op reference.
    #[arg(long, value_enum, default_value_t = ConvPath::Fused)]
    path: ConvPath,
    /// The host kernel of the fused path (flex, ndarray); one this CPU lacks is an error.
    #[arg(long, value_enum, default_value_t = HostKernel::Auto)]
    kernel: HostKernel,
    /// Write a self-describing record of one evaluation (.npy files and layer.json) into DIR.
    #[arg(long, value_name = "DIR")]
    dump: Option<PathBuf>,
    /// Sort the cloud into Morton order before the search (timed with it), as the training
    /// data path orders every drawn example.
    #[arg(long)]
    reorder: bool,
}

impl From<LayerArgs> for LayerBench {
    fn from(a: LayerArgs) -> Self {
        let LayerArgs {
            points,
            neighbors,
            channels,
            kernel_hidden,
            kernel_layers,
            activation,
            form,
            normalize,
            bias,
            radius,
            queries,
            second_cloud,
            slot_weights,
            reps,
            seed,
            device,
            path,
            kernel,
            dump,
            reorder,
        } = a;
        LayerBench {
            points,
            neighbors,
            channels,
            kernel_hidden,
            kernel_layers,
            activation,
            form,
            normalize,
            bias,
            radius,
            queries,
            second_cloud,
            slot_weights,
            reps,
            seed,
            device,
            path,
            kernel,
            dump,
            reorder,
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<serde_json::Value> {
    let reps = match &cli.command {
        Command::Knn { reps, .. }
        | Command::Layer(LayerArgs { reps, .. })
        | Command::Infer { reps, .. }
        | Command::Network { reps, .. }
        | Command::TrainStep { reps, .. }
        | Command::S3disParse { reps, .. } => Some(*reps),
        Command::Synth { .. } => None,
    };
    anyhow::ensure!(reps != Some(0), "--reps must be at least 1 (the median of the timed repetitions is reported)");
    Ok(match cli.command {
        Command::Knn { input, k, reps, device, dump, reorder } => {
            anyhow::ensure!(k > 0, "--k must be at least 1");
            run_knn_bench(&KnnBench { input, k, reps, device, dump, reorder })?
        }
        Command::Layer(args) => run_layer_bench(&args.into())?,
        Command::Infer { frame, neighbors, channels, layers, kernel_hidden, reps, no_fold, no_reorder, path, kernel, seed, device } => {
            anyhow::ensure!(
                neighbors > 0 && channels > 0 && layers > 0 && kernel_hidden > 0,
                "--neighbors, --channels, --layers and --kernel-hidden must be at least 1"
            );
            run_infer_bench(&InferBench {
                frame,
                neighbors,
                channels,
                layers,
                kernel_hidden,
                reps,
                fold: !no_fold,
                reorder: !no_reorder,
                path,
                kernel,
                seed,
                device,
            })?
        }
        Command::Network {
            config,
            frame,
            reps,
            reorder,
            model,
            dump,
            clouds,
            points,
            neighbors,
            layers,
            width,
            kernel_hidden,
            kernel,
            seed,
            device,
        } => match (model, dump, config, frame) {
            (Some(model), Some(dir), _, _) => run_network_dump(&NetworkDump {
                model,
                dir,
                clouds,
                points,
                neighbors,
                layers,
                width,
                kernel_hidden,
                seed,
                device,
                kernel,
            })?,
            (_, _, Some(config), Some(frame)) => run_network_bench(&NetworkBench { config, frame, reps, reorder, seed, device, kernel })?,
            _ => anyhow::bail!("network: give --config and --frame to time an experiment's network, or --model and --dump to dump one"),
        },
        Command::TrainStep { points, neighbors, channels, layers, kernel_hidden, reps, path, kernel, seed, device, reorder } => {
            anyhow::ensure!(
                points > 0 && neighbors > 0 && channels > 0 && layers > 0 && kernel_hidden > 0,
                "--points, --neighbors, --channels, --layers and --kernel-hidden must be at least 1"
            );
            run_train_step_bench(&TrainStepBench {
                points,
                neighbors,
                channels,
                layers,
                kernel_hidden,
                reps,
                path,
                kernel,
                seed,
                device,
                reorder,
            })?
        }
        Command::S3disParse { input, reps } => run_s3dis_parse_bench(&S3disParseBench { input, reps })?,
        Command::Synth { dataset, out, clouds, points, seed, sequences, quiet } => {
            anyhow::ensure!(clouds > 0, "--clouds must be at least 1");
            anyhow::ensure!(points != Some(0), "--points must be at least 1");
            let opts = SynthBench { dataset, out, clouds, points, seed, sequences };
            let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(opts.total_clouds() as u64) };
            bar.set_style(
                ProgressStyle::with_template(&format!("{} {{pos}}/{{len}} [{{bar:30}}] {{elapsed_precise}} eta {{eta}}", dataset.name()))
                    .expect("a valid template"),
            );
            let line = run_synth_bench(&opts, &|| bar.inc(1))?;
            bar.finish_and_clear();
            if let Some(empty) = empty_sequences(&line) {
                eprintln!("note: {empty} got no scan (fewer --clouds than --sequences); a config whose splits name them will not load");
            }
            line
        }
    })
}

/// The SemanticKITTI sequences of a synth line that got no scan, listed, or `None`.
fn empty_sequences(line: &serde_json::Value) -> Option<String> {
    let folders = line.get("clouds_per_folder")?.as_object()?;
    let empty: Vec<&str> = folders
        .iter()
        .filter(|(folder, n)| folder.starts_with("sequences/") && n.as_u64() == Some(0))
        .map(|(folder, _)| folder.as_str())
        .collect();
    (!empty.is_empty()).then(|| empty.join(", "))
}

fn main() -> ExitCode {
    pccn::memory::retain_freed_memory();
    match run(Cli::parse()) {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("pccn-bench: {err:#}");
            ExitCode::FAILURE
        }
    }
}
