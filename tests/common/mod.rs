//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use burn::tensor::{Device, Tensor, TensorData};
use pccn::DeviceChoice;

/// Says something every test run must show, passing tests included: the test harness captures
/// `println!` and `eprintln!` of passing tests, but not writes to the stderr handle itself.
pub fn notice(message: &str) {
    use std::io::Write;
    let test = std::thread::current().name().unwrap_or("a test").to_string();
    let _ = writeln!(std::io::stderr(), "NOTICE ({test}): {message}");
}

/// `../shared/data/<sub>` seen from the crate root, or `None` (with a notice) when absent.
pub fn shared_data(sub: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(sub);
    if dir.exists() {
        Some(dir)
    } else {
        notice(&format!("{} is absent; skipped the part of this test that reads it", dir.display()));
        None
    }
}

/// The devices every cross-backend test runs on. wgpu is left out only when
/// `PCCN_TEST_SKIP_WGPU=1` (with a notice): CI installs Mesa's CPU Vulkan driver so it runs.
pub fn test_devices() -> Vec<DeviceChoice> {
    if std::env::var("PCCN_TEST_SKIP_WGPU").as_deref() == Ok("1") {
        notice("PCCN_TEST_SKIP_WGPU=1, not testing the wgpu backend");
        vec![DeviceChoice::FLEX, DeviceChoice::NDARRAY]
    } else {
        DeviceChoice::ALL.to_vec()
    }
}

/// A `[rows, cols]` tensor from host data.
pub fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

/// Host copy of any float tensor.
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

/// Asserts `max |a - b| <= tol * max(1, max |a|)`, naming `what` and the worst element.
pub fn assert_close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let scale = a.iter().fold(1.0f32, |s, x| s.max(x.abs()));
    let (worst, diff) = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .enumerate()
        .fold((0, 0.0f32), |(wi, wd), (i, d)| if d > wd || d.is_nan() { (i, d) } else { (wi, wd) });
    assert!(
        diff <= tol * scale,
        "{what}: max |a - b| = {diff} at element {worst} ({} vs {}), allowed {} (tol {tol} x scale {scale})",
        a[worst],
        b[worst],
        tol * scale
    );
}

/// A fresh, empty temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pccn-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A tiny experiment (a few small generated rooms, a 2-layer network) that trains in about a
/// second per epoch, written to `dir/tiny.ron`.
pub fn tiny_experiment(dir: &std::path::Path, epochs: usize, learning_rate: f64) -> PathBuf {
    let text = format!(
        r#"// a tiny experiment for tests
Experiment(
    name: "tiny",
    dataset: SyntheticRooms(train_rooms: 4, val_rooms: 2, test_rooms: 2, points_per_room: 384, seed: 3),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (
        epochs: {epochs},
        batch_size: 2,
        learning_rate: {learning_rate:e},
        seed: 5,
        keep_last: 10,
    ),
    neighbors: Knn(k: 8),
    device: flex,
    output: "{}",
)
"#,
        dir.join("run").display()
    );
    let path = dir.join("tiny.ron");
    std::fs::write(&path, text).unwrap();
    path
}

/// Held by every test that trains in this process. Training seeds the device's random generator
/// (`Device::seed`) and draws the initial parameters from it; that generator is shared by the
/// whole process, so two trainings at once on different test threads would interleave their
/// draws and neither would be reproducible.
pub fn training_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}
