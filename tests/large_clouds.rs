//! Clouds larger than memory: `pccn-predict` with `Blocks` reads a LAS (or text) file in chunks
//! and runs it in tiles, so every point is classified, the outputs are complete, a file that one
//! tile holds gets the whole-cloud prediction, and peak memory does not grow with the file.

mod common;

use std::path::Path;
use std::process::Command;

use pccn::data::{AerialSynth, write_synthetic_aerial_las};
use pccn::experiment::Overrides;
use pccn::io::{ReadOptions, read_point_file};
use pccn::predict::{PredictOptions, predict_files};
use pccn::train::{TrainOptions, train};

/// A trained tiny network (xyz + rgb rooms) in `dir/run`.
fn trained(dir: &Path) {
    let _lock = common::training_lock();
    let config = common::tiny_experiment(dir, 1, 0.01);
    let experiment = pccn::experiment::Experiment::load(&config, &Overrides::default()).unwrap();
    train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();
}

fn aerial(dir: &Path, points: usize) -> std::path::PathBuf {
    let out = dir.join(format!("aerial-{points}"));
    write_synthetic_aerial_las(&out, &AerialSynth { tiles: 1, points_per_tile: points, seed: 2 }, &|| {}).unwrap();
    out.join("tile_000.las")
}

/// The points of `las` as a text file `x y z red green blue` (8-bit colours) beside it.
fn as_text(las: &Path) -> std::path::PathBuf {
    use std::io::Write;
    let table = read_point_file(las, &ReadOptions::default()).unwrap();
    let (positions, colours) = (table.positions().unwrap(), table.colours().unwrap());
    let path = las.with_extension("txt");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    for (p, c) in positions.chunks_exact(3).zip(colours.chunks_exact(3)) {
        let [x, y, z] = [0, 1, 2].map(|a| f64::from(p[a]) + table.origin[a]);
        let [r, g, b] = [0, 1, 2].map(|a| (c[a] * 255.0).round() as u8);
        writeln!(out, "{x:.3} {y:.3} {z:.3} {r} {g} {b}").unwrap();
    }
    out.flush().unwrap();
    path
}

fn eval_set(value: &str) -> Overrides {
    Overrides { set: vec![format!("sampling.eval={value}").parse().unwrap()], ..Overrides::default() }
}

#[test]
fn a_las_file_in_tiles_is_classified_everywhere() {
    let dir = common::temp_dir("large-clouds-tiles");
    trained(&dir);
    let las = aerial(&dir, 30_000);
    let options = PredictOptions {
        checkpoint: dir.join("run"),
        inputs: vec![las.clone()],
        output: dir.join("tiles"),
        overrides: eval_set("Blocks(points: 4096)"),
        read: ReadOptions::default(),
        top: 5,
        quiet: true,
        keep_batch_norm: false,
        html: true,
    };
    let report = predict_files(&options).unwrap();
    assert_eq!(report.files[0].points, 30_000);
    assert!(!report.files[0].classes.contains_key("not predicted"), "{:?}", report.files[0].classes);
    assert_eq!(report.files[0].outputs.len(), 3, "PLY, LAS and page: {:?}", report.files[0].outputs);
    let ply = read_point_file(&dir.join("tiles/tile_000.pred.ply"), &ReadOptions::default()).unwrap();
    let copy = read_point_file(&dir.join("tiles/tile_000.pred.las"), &ReadOptions::default()).unwrap();
    let original = read_point_file(&las, &ReadOptions::default()).unwrap();
    let classes = ply.labels("class").unwrap();
    assert_eq!(classes.len(), 30_000);
    assert!(classes.iter().all(|&c| c < 13), "every point has one of the 13 classes");
    assert_eq!(copy.labels("classification").unwrap(), classes, "the LAS copy carries the same classes");
    assert_eq!(copy.column("intensity"), original.column("intensity"), "and the rest of each record");
    let (written, read) = (ply.positions().unwrap(), original.positions().unwrap());
    for (i, (a, b)) in written.iter().zip(&read).enumerate() {
        let (a, b) = (f64::from(*a) + ply.origin[i % 3], f64::from(*b) + original.origin[i % 3]);
        assert!((a - b).abs() < 1e-3, "the PLY's points are the file's ({a} vs {b})");
    }
    assert!(std::fs::read_dir(dir.join("tiles")).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains("tiles.")));

    // Blocks larger than the file: one tile, whose block is the whole file, so the classes are
    // those of the whole-cloud pass.
    let one_tile =
        predict_files(&PredictOptions { overrides: eval_set("Blocks(points: 100000)"), output: dir.join("one"), ..options.clone() });
    one_tile.unwrap();
    let whole = predict_files(&PredictOptions { overrides: eval_set("EveryPoint"), output: dir.join("whole"), ..options });
    whole.unwrap();
    let read_classes =
        |sub: &str| read_point_file(&dir.join(sub).join("tile_000.pred.ply"), &ReadOptions::default()).unwrap().labels("class").unwrap();
    assert_eq!(read_classes("one"), read_classes("whole"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Peak memory (MB) that `pccn-predict` reports for one file.
fn predict_peak(dir: &Path, las: &Path, out: &str) -> f64 {
    let output = Command::new(env!("CARGO_BIN_EXE_pccn-predict"))
        .args(["--checkpoint", dir.join("run").to_str().unwrap(), "--input", las.to_str().unwrap(), "--quiet"])
        .args(["--output", dir.join(out).to_str().unwrap(), "--set", "sampling.eval=Blocks(points: 8192)"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout).to_string() + &String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{text}");
    let line = text.lines().find(|l| l.contains("peak memory")).unwrap_or_else(|| panic!("no peak in {text}"));
    line.split("peak memory ").nth(1).and_then(|rest| rest.split_whitespace().next()).unwrap().parse().unwrap()
}

#[test]
fn memory_in_tiles_does_not_grow_with_the_file() {
    let dir = common::temp_dir("large-clouds-memory");
    trained(&dir);
    let small = aerial(&dir, 100_000);
    let large = aerial(&dir, 800_000);
    for (small, large) in [(small.clone(), large.clone()), (as_text(&small), as_text(&large))] {
        let (small_peak, large_peak) = (predict_peak(&dir, &small, "small"), predict_peak(&dir, &large, "large"));
        // Read whole, 700,000 more points would cost about 130 MB (185 bytes a point in blocks
        // before this reader); in tiles they cost 2 bytes each and the grid.
        assert!(
            large_peak < small_peak + 30.0,
            "{}: peak {small_peak} MB for 100,000 points, {large_peak} MB for 800,000",
            large.display()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
