//! `scripts/reproduce_paper.sh` end to end: synthetic S3DIS, SemanticKITTI, KITTI tracking and
//! ModelNet40 in their own layouts at full per-file size (`pccn-bench synth`), every experiment
//! of the paper's tables trained for one step with the full experiment files' networks and
//! evaluated, with the binaries cargo built for this test; `tables.md` holds every table and
//! row. Run again, the finished rows are kept (nothing retrained or re-evaluated); a row whose
//! scores are gone is evaluated again without training.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Instant, SystemTime};

/// The experiments of the paper's tables, in the script's order, with their table rows.
const ROWS: [(&str, &str); 8] = [
    ("s3dis", "Table 1: S3DIS"),
    ("driving", "Table 2: driving"),
    ("driving_pointnet", "Table 2: driving"),
    ("driving_fcn", "Table 2: driving"),
    ("driving_fcn_pccn", "Table 2: driving"),
    ("lidar_flow_fcn", "Table 3: lidar flow"),
    ("lidar_flow", "Table 3: lidar flow"),
    ("modelnet40", "ModelNet40"),
];

/// What the test shrinks, each a `--set` or `--eval-set` of the script, so that it runs in about
/// five minutes on two CPU cores (with only the splits shrunk it took 18 minutes there, the cores
/// shared with another build, 2026-12-21): the splits name the few sequences written; the
/// 3D-FCNs' grid keeps the full configs' 0.2 m voxels and 6.4 m height over 51.2 m x 25.6 m
/// instead of 160 m x 80 m (the same network, a tenth of the voxels); validation and evaluation
/// of the point networks score 8,192 drawn points of a scan instead of every point. The
/// networks and the training examples are the full experiment files' own.
const SETTINGS: [(&str, &str); 10] = [
    ("--set", r#"driving*:dataset.train=[(sequence: "00")]"#),
    ("--set", r#"driving*:dataset.val=[(sequence: "10")]"#),
    ("--set", r#"driving*:dataset.test=[(sequence: "08")]"#),
    ("--set", r#"lidar_flow*:dataset.train=[(source: KittiTracking, sequence: "0000")]"#),
    ("--set", r#"lidar_flow*:dataset.test=[(source: KittiTracking, sequence: "0017")]"#),
    ("--set", "driving_fcn*:model.fcn.grid=(min: (-25.6, -12.8, -3.2), max: (25.6, 12.8, 3.2), voxel: 0.2)"),
    ("--set", "lidar_flow*:model.fcn.grid=(min: (-25.6, -12.8, -3.2), max: (25.6, 12.8, 3.2), voxel: 0.2)"),
    ("--set", "driving:sampling.eval=NearestSample(points: 8192)"),
    ("--set", "driving_fcn_pccn:sampling.eval=NearestSample(points: 8192)"),
    ("--eval-set", "driving_pointnet:sampling.eval=NearestSample(points: 8192)"),
];

fn synth(args: &[&str]) {
    let output = Command::new(env!("CARGO_BIN_EXE_pccn-bench")).arg("synth").args(args).arg("--quiet").output().expect("pccn-bench runs");
    assert!(output.status.success(), "pccn-bench synth {args:?}: {}", String::from_utf8_lossy(&output.stderr));
}

/// Runs the script with `extra` after the data roots and settings; its stdout, or a panic with
/// both streams.
fn script(dir: &Path, extra: &[&str]) -> String {
    let bin = Path::new(env!("CARGO_BIN_EXE_pccn-train")).parent().expect("a folder");
    assert_eq!(Path::new(env!("CARGO_BIN_EXE_pccn-eval")).parent(), Some(bin), "pccn-train and pccn-eval side by side");
    let mut command = Command::new("bash");
    command.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/reproduce_paper.sh")).env("PCCN_BIN", bin);
    for (flag, root) in [
        ("--s3dis", "s3dis"),
        ("--semantic-kitti", "semantic_kitti"),
        ("--kitti-tracking", "kitti_tracking"),
        ("--modelnet40", "modelnet40"),
    ] {
        command.arg(flag).arg(dir.join(root));
    }
    command.arg("--out").arg(dir.join("paper")).args(["--max-steps", "1"]);
    for (flag, setting) in SETTINGS {
        command.args([flag, setting]);
    }
    let output = command.args(extra).output().expect("bash runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "reproduce_paper.sh {extra:?} failed:\n{stdout}\n{stderr}");
    stdout.into_owned()
}

/// Every file under `dir` (recursively) with its modification time.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, SystemTime> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(snapshot(&path));
        } else {
            files.insert(path.clone(), std::fs::metadata(&path).unwrap().modified().unwrap());
        }
    }
    files
}

/// The lines of `tables.md` that are rows of the experiments, by experiment.
fn rows(tables: &str) -> BTreeMap<&'static str, String> {
    ROWS.iter()
        .filter_map(|(name, _)| tables.lines().find(|l| l.contains(&format!("| `{name}` |"))).map(|l| (*name, l.to_string())))
        .collect()
}

#[test]
fn the_script_reproduces_every_table_on_synthetic_data_and_keeps_finished_rows() {
    let dir = common::temp_dir("reproduce-paper");
    let path = |sub: &str| dir.join(sub).to_str().unwrap().to_string();
    // S3DIS: a room in Area_1 (training) and one in Area_5 (test), of 500,000 points each
    // (real rooms hold about 0.1-9 million); SemanticKITTI: a scan of 00 (train), 08 (test) and
    // 10 (validation); KITTI tracking: 3 sweeps of 0000 (train) and 0017 (test); ModelNet40: a
    // mesh per class and split.
    synth(&["--dataset", "s3dis", "--out", &path("s3dis"), "--clouds", "2", "--points", "500000"]);
    synth(&["--dataset", "semantic-kitti", "--out", &path("semantic_kitti"), "--clouds", "3", "--sequences", "00,08,10"]);
    synth(&["--dataset", "kitti-tracking", "--out", &path("kitti_tracking"), "--clouds", "3", "--sequences", "0000,0017"]);
    synth(&["--dataset", "modelnet40", "--out", &path("modelnet40"), "--clouds", "1"]);

    let started = Instant::now();
    let first = script(&dir, &[]);
    common::notice(&format!("the first run of reproduce_paper.sh took {:.0} s", started.elapsed().as_secs_f64()));
    let out = dir.join("paper");
    for (name, _) in ROWS {
        assert!(first.contains(&format!("== {name}: training")), "{name} was trained:\n{first}");
        assert!(out.join(name).join("test.json").is_file(), "{name} was evaluated");
    }
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    for title in ["## Table 1: S3DIS, Area 5", "## Table 2: driving scenes", "## Table 3: lidar flow", "## ModelNet40 classification"] {
        assert!(tables.contains(title), "{title} in\n{tables}");
    }
    let found = rows(&tables);
    let walls: Vec<String> =
        found.iter().map(|(name, row)| format!("{name} {}", row.split('|').rev().nth(2).unwrap_or("?").trim())).collect();
    common::notice(&format!("wall time per row (train + eval): {}", walls.join(", ")));
    for (name, table) in ROWS {
        let row = found.get(name).unwrap_or_else(|| panic!("no row of {name} in\n{tables}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert!(cells.contains(&"flex") && cells.iter().any(|c| c.ends_with(" s") || c.contains("min")), "{name}: {row}");
        assert!(cells.iter().any(|c| c.starts_with("1 step")), "{name} trained one step: {row}");
        let at = tables.find(row.as_str()).unwrap();
        let heading = tables[..at].rfind("\n## ").map(|h| &tables[h + 1..at]).unwrap_or_default();
        assert!(heading.starts_with(&format!("## {table}")), "{name}'s row is under `{table}`:\n{tables}");
    }
    for paper in ["58.27", "67.01", "41.09", "46.35", "58.06", "9.34", "74.66", "20.34", "7.81", "19.84", "5.97", "88.9"] {
        assert!(tables.contains(&format!("| {paper} |")) || tables.contains(&format!("| {paper} + ")), "the paper's {paper} in\n{tables}");
    }

    // Again: every row is kept, nothing is trained or evaluated, the same rows are written.
    let before = snapshot(&out);
    let again = script(&dir, &[]);
    for (name, _) in ROWS {
        assert!(again.contains(&format!("== {name}: finished earlier")), "{name} kept:\n{again}");
    }
    assert!(!again.contains("training") && !again.contains("evaluating"), "{again}");
    let after = snapshot(&out);
    let changed: Vec<&PathBuf> =
        after.iter().filter(|(p, t)| before.get(*p) != Some(t) && !p.ends_with("tables.md")).map(|(p, _)| p).collect();
    assert!(changed.is_empty(), "files the second run changed: {changed:?}");
    assert_eq!(rows(&std::fs::read_to_string(out.join("tables.md")).unwrap()), found, "the same rows");

    // A row whose scores are gone is evaluated again, from the run at its step limit: not trained.
    std::fs::remove_file(out.join("modelnet40/test.json")).unwrap();
    let checkpoints = snapshot(&out.join("modelnet40/checkpoints"));
    let third = script(&dir, &["--only", "modelnet40"]);
    assert!(third.contains("== modelnet40: the run is at step 1 of --max-steps 1: evaluating it"), "{third}");
    assert_eq!(snapshot(&out.join("modelnet40/checkpoints")), checkpoints, "no checkpoint written");
    assert!(out.join("modelnet40/test.json").is_file());
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(rows(&tables)["s3dis"] == found["s3dis"], "rows outside --only are kept: {tables}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_roots_and_runs_skip_their_experiments_with_a_notice() {
    let dir = common::temp_dir("reproduce-paper-skips");
    let kitti = dir.join("semantic_kitti");
    synth(&["--dataset", "semantic-kitti", "--out", kitti.to_str().unwrap(), "--clouds", "1", "--points", "4000", "--sequences", "00"]);
    let bin = Path::new(env!("CARGO_BIN_EXE_pccn-train")).parent().expect("a folder");
    let out = dir.join("paper");
    // SemanticKITTI given as the folder holding `dataset/`, as its download unpacks.
    let holder = dir.join("download");
    std::fs::create_dir_all(&holder).unwrap();
    std::fs::rename(&kitti, holder.join("dataset")).unwrap();
    let output = Command::new("bash")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/reproduce_paper.sh"))
        .env("PCCN_BIN", bin)
        .arg("--semantic-kitti")
        .arg(&holder)
        .arg("--modelnet40")
        .arg(dir.join("nowhere"))
        .arg("--out")
        .arg(&out)
        .args(["--only", "s3dis,driving_fcn_pccn,lidar_flow,modelnet40"])
        .output()
        .expect("bash runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "nothing failed, so the script succeeds: {stderr}");
    for notice in [
        "holds no modelnet40 layout",
        "notice: s3dis skipped: no --s3dis root",
        "notice: driving_fcn_pccn skipped: it starts from the driving_fcn run",
        "notice: lidar_flow skipped: no --kitti-tracking root",
        "notice: modelnet40 skipped: no --modelnet40 root",
    ] {
        assert!(stderr.contains(notice), "`{notice}` in:\n{stderr}");
    }
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    let found = rows(&tables);
    for (name, status) in [
        ("s3dis", "skipped: no --s3dis root"),
        ("driving", "not run (not in --only)"),
        ("driving_fcn_pccn", "skipped: needs the driving_fcn run"),
        ("lidar_flow", "skipped: no --kitti-tracking root"),
        ("modelnet40", "skipped: no --modelnet40 root"),
    ] {
        assert!(found[name].contains(status), "{name}: {}", found[name]);
    }
    let unknown = Command::new("bash")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/reproduce_paper.sh"))
        .env("PCCN_BIN", bin)
        .args(["--only", "table9"])
        .output()
        .expect("bash runs");
    assert_eq!(unknown.status.code(), Some(2), "an unknown experiment is refused");
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("no experiment `table9`"));
    std::fs::remove_dir_all(&dir).ok();
}
