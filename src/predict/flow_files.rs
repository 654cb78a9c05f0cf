//! Scene flow between two of the user's clouds: every point of the first frame gets its motion
//! towards the second, written as PLY (`x y z fx fy fz`) with a flow picture and an overlay.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::Device;
use indicatif::ProgressBar;

use super::input_files::InputFile;
use super::report::{FilePrediction, PredictOptions};
use crate::data::FlowSample;
use crate::error::{PccnError, Result};
use crate::eval::{TrainedRun, predict_flow};
use crate::geometry::{CloudBatch, NeighborWindow, VoxelGrid, search_neighbors};
use crate::io::{PointTable, read_point_file, write_atomically};
use crate::models::{FlowNet, build_flow_model, model_grid};

/// The flow of every point of `first` towards `second` (both whole, as read: they must be in
/// the frame the network was trained in), `[n, 3]`.
///
/// # Errors
/// A frame without x/y/z or without enough points for the neighbourhood.
pub fn predict_table_flow(
    model: &FlowNet,
    first: &PointTable,
    second: &PointTable,
    window: NeighborWindow,
    grid: &VoxelGrid,
    device: &Device,
) -> Result<FlowSample> {
    let source = first.positions()?;
    let target = second.positions()?;
    for (table, points) in [(first, &source), (second, &target)] {
        if points.is_empty() {
            return Err(PccnError::format(&table.path, "holds no point"));
        }
    }
    let own = CloudBatch::single(source.clone(), 3);
    let other = CloudBatch::single(target.clone(), 3);
    let source_neighbors = search_neighbors(&own, &own, window).map_err(|e| PccnError::format(&first.path, e.to_string()))?;
    let cross_neighbors = search_neighbors(&other, &own, window).map_err(|e| PccnError::format(&second.path, e.to_string()))?;
    let name = first.path.file_stem().map_or_else(|| "frame".to_string(), |s| s.to_string_lossy().into_owned());
    let full_frames = [source.clone(), target.clone()];
    let mut sample = FlowSample { name, flow: vec![0.0; source.len()], source, target, source_neighbors, cross_neighbors, full_frames };
    sample.flow = predict_flow(model, std::slice::from_ref(&sample), 1, grid, device).pop().expect("one pair in, one flow out");
    Ok(sample)
}

/// Writes `dir/<stem>.flow.ply` (the first frame's points with `fx fy fz`), `<stem>.flow.png`
/// (the flow from above, coloured by direction and length) and `<stem>.overlay.png` (the second
/// frame and the first moved by the flow). Returns the files written.
pub fn write_flow_files(dir: &Path, stem: &str, pair: &FlowSample, origin: [f64; 3]) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
    let ply = dir.join(format!("{stem}.flow.ply"));
    write_atomically(&ply, &flow_ply_bytes(&pair.source, &pair.flow, origin))?;
    // Seen from above as the evaluation's pictures are: the training pairs' y axis is up.
    let top_down = |v: &[f32]| -> Vec<f32> { v.chunks_exact(3).flat_map(|p| [p[0], p[2], p[1]]).collect() };
    let scale = pair.flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[2] * f[2]).sqrt()).fold(0.0f32, f32::max).max(1e-3);
    let picture = dir.join(format!("{stem}.flow.png"));
    crate::viz::write_png(&picture, &crate::viz::flow_figure(&top_down(&pair.source), &top_down(&pair.flow), scale, 800))?;
    let warped: Vec<f32> = pair.source.iter().zip(&pair.flow).map(|(p, f)| p + f).collect();
    let overlay = dir.join(format!("{stem}.overlay.png"));
    crate::viz::write_png(&overlay, &crate::viz::overlay_figure(&top_down(&pair.target), &top_down(&warped), 800))?;
    Ok(vec![ply, picture, overlay])
}

/// Binary little-endian PLY: x y z (double when `origin` is not zero) and float fx fy fz.
fn flow_ply_bytes(positions: &[f32], flow: &[f32], origin: [f64; 3]) -> Vec<u8> {
    let n = positions.len() / 3;
    let double = origin != [0.0; 3];
    let coordinate = if double { "double" } else { "float" };
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment scene flow written by pccn-predict\nelement vertex {n}\n\
         property {coordinate} x\nproperty {coordinate} y\nproperty {coordinate} z\n\
         property float fx\nproperty float fy\nproperty float fz\nend_header\n"
    );
    let mut bytes = Vec::with_capacity(header.len() + n * if double { 36 } else { 24 });
    bytes.extend(header.as_bytes());
    for (p, f) in positions.chunks_exact(3).zip(flow.chunks_exact(3)) {
        for a in 0..3 {
            if double {
                bytes.extend((p[a] as f64 + origin[a]).to_le_bytes());
            } else {
                bytes.extend(p[a].to_le_bytes());
            }
        }
        for v in f {
            bytes.extend(v.to_le_bytes());
        }
    }
    bytes
}

/// The flow from each input file to the next by the network of `run`: `(what the network
/// reads, one prediction per pair)`.
pub(super) fn predict_flow_files(
    run: &TrainedRun,
    inputs: &[InputFile],
    options: &PredictOptions,
    device: &Device,
    bar: &ProgressBar,
) -> Result<(String, Vec<FilePrediction>)> {
    let spec = run.experiment.spec();
    if inputs.len() < 2 {
        return Err(PccnError::Unsupported(format!(
            "{}: a scene-flow checkpoint needs two clouds (or more: the flow from each to the next), got {}",
            run.checkpoint.location().display(),
            inputs.len()
        )));
    }
    let model = build_flow_model(&spec.model, device).and_then(|m| run.checkpoint.load_model(m))?;
    let grid = model_grid(&spec.model).expect("a flow network reads a grid");
    let mut files = Vec::with_capacity(inputs.len() - 1);
    let mut second = read_point_file(&inputs[0].path, &options.read)?;
    for pair in inputs.windows(2) {
        let started = Instant::now();
        let first = std::mem::replace(&mut second, read_point_file(&pair[1].path, &options.read)?);
        let sample = predict_table_flow(&model, &first, &second, spec.neighbors, &grid, device)?;
        let outputs = write_flow_files(&options.output, &pair[0].stem, &sample, first.origin)?;
        let mean = sample.flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() as f64).sum::<f64>()
            / first.len().max(1) as f64;
        files.push(FilePrediction {
            input: format!("{} -> {}", pair[0].path.display(), pair[1].path.display()),
            points: first.len(),
            classes: BTreeMap::new(),
            top: vec![],
            mean_flow: Some(mean),
            outputs: outputs.iter().map(|p| p.display().to_string()).collect(),
            seconds: started.elapsed().as_secs_f64(),
        });
        bar.inc(1);
    }
    Ok(("xyz of both frames, as read".to_string(), files))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{ReadOptions, read_point_file};

    #[test]
    fn the_flow_ply_reads_back_with_its_flow_columns() {
        let path = std::env::temp_dir().join(format!("pccn-flow-ply-{}.ply", std::process::id()));
        let positions = [1.0, 2.0, 3.0, -1.0, 0.5, 0.0];
        let flow = [0.1, 0.0, -0.2, 0.0, 0.3, 0.0];
        for origin in [[0.0; 3], [500_000.0, 4_000_000.0, 10.0]] {
            std::fs::write(&path, flow_ply_bytes(&positions, &flow, origin)).unwrap();
            let table = read_point_file(&path, &ReadOptions::default()).unwrap();
            assert_eq!(table.column("fx").unwrap(), &[0.1, 0.0]);
            assert_eq!(table.column("fz").unwrap(), &[-0.2, 0.0]);
            let back: Vec<f64> = table.positions().unwrap().iter().enumerate().map(|(i, &p)| p as f64 + table.origin[i % 3]).collect();
            for (b, (p, o)) in back.iter().zip(positions.iter().zip(origin.iter().cycle())) {
                assert!((b - (*p as f64 + o)).abs() < 0.5, "{b} vs {p} + {o}");
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}
