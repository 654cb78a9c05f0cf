//! Experiment files: what parses, and the errors for what does not, each naming the file, the
//! line and column, and the field.

mod common;

use std::path::{Path, PathBuf};

use pccn::DeviceChoice;
use pccn::config::ConfigError;
use pccn::experiment::{Experiment, Overrides};

fn demo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/demo.ron")
}

fn demo_text() -> String {
    std::fs::read_to_string(demo()).unwrap()
}

/// The demo text with `from` replaced by `to` (which must occur).
fn edited(from: &str, to: &str) -> String {
    let text = demo_text();
    assert!(text.contains(from), "configs/demo.ron no longer contains `{from}`");
    text.replace(from, to)
}

fn error_of(text: &str) -> ConfigError {
    Experiment::from_source(Path::new("configs/edited.ron"), text, &Overrides::default()).unwrap_err()
}

#[test]
fn the_shipped_demo_parses_and_round_trips() {
    let experiment = Experiment::load(&demo(), &Overrides::default()).unwrap();
    assert_eq!(experiment.spec().name, "demo");
    assert_eq!(experiment.run_dir(), PathBuf::from("checkpoints/demo"));
    let again = Experiment::from_source(Path::new("copy.ron"), &experiment.to_ron(), &Overrides::default()).unwrap();
    assert_eq!(again.spec(), experiment.spec());
}

#[test]
fn a_misspelled_field_is_an_error_with_its_position() {
    let text = edited("learning_rate: 0.01", "learnig_rate: 0.01");
    let err = error_of(&text).to_string();
    assert!(err.starts_with("configs/edited.ron:"), "{err}");
    assert!(err.contains("learnig_rate"), "{err}");
    let line = text.lines().position(|l| l.contains("learnig_rate")).unwrap() + 1;
    assert!(err.contains(&format!(":{line}:")), "expected line {line}: {err}");
}

#[test]
fn a_wrong_type_is_an_error_with_its_position() {
    let text = edited("epochs: 28", "epochs: \"twenty\"");
    let err = error_of(&text).to_string();
    let line = text.lines().position(|l| l.contains("twenty")).unwrap() + 1;
    assert!(err.contains(&format!("edited.ron:{line}:")), "{err}");
}

#[test]
fn impossible_values_name_the_field_and_line() {
    let text = edited("Knn(k: 16)", "Knn(k: 0)");
    let err = error_of(&text);
    assert_eq!(err.field(), Some("neighbors.k"));
    let line = text.lines().position(|l| l.contains("Knn(k: 0)")).unwrap() + 1;
    assert!(err.to_string().contains(&format!("edited.ron:{line}:")), "{err}");

    let text = edited("learning_rate: 0.01", "learning_rate: -0.01");
    let err = error_of(&text);
    assert_eq!(err.field(), Some("training.learning_rate"));
    assert!(err.to_string().contains("-0.01"), "{err}");

    let text = edited("batch_size: 2", "batch_size: 0");
    assert_eq!(error_of(&text).field(), Some("training.batch_size"));
    let text = edited("kernel_hidden: [16]", "kernel_hidden: []");
    assert_eq!(error_of(&text).field(), Some("model.kernel_hidden"));

    // Sizes no network can have are refused before anything is built from them.
    let text = edited("kernel_hidden: [16]", "kernel_hidden: [16, 99999999]");
    assert_eq!(error_of(&text).field(), Some("model.kernel_hidden"));
    let text = edited("layers: 5", "layers: 999999999999");
    let err = error_of(&text);
    assert_eq!(err.field(), Some("model.layers"));
    assert!(err.to_string().contains("at most 1024"), "{err}");
}

#[test]
fn a_missing_data_folder_says_what_belongs_there_and_where_it_comes_from() {
    let text = r#"Experiment(
    name: "s3dis",
    dataset: S3dis(root: "/nowhere/Stanford3dDataset_v1.2_Aligned_Version"),
    model: IndoorPccn(layers: 8, hidden: 32, last: 128, kernel_hidden: [32]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001),
    neighbors: Knn(k: 16),
)"#;
    let err = error_of(text);
    assert_eq!(err.field(), Some("dataset.root"));
    let message = err.to_string();
    assert!(message.contains("edited.ron:3:"), "{message}");
    assert!(message.contains("does not exist") && message.contains("Area_1") && message.contains("get it from"), "{message}");
}

#[test]
fn overrides_are_applied_and_saved_with_the_run() {
    let overrides = Overrides {
        device: Some(DeviceChoice::NDARRAY),
        devices: Some(vec![DeviceChoice::FLEX, "wgpu:1".parse().unwrap()]),
        epochs: Some(3),
        output: Some(PathBuf::from("/tmp/somewhere")),
        data_root: None,
        set: vec![],
    };
    let experiment = Experiment::load(&demo(), &overrides).unwrap();
    assert_eq!(experiment.spec().training.epochs, 3);
    assert_eq!(experiment.run_dir(), PathBuf::from("/tmp/somewhere"));
    let saved = experiment.to_ron();
    assert!(saved.contains("epochs: 3") && saved.contains("device: ndarray"), "{saved}");
    assert!(saved.contains("devices: [") && saved.contains(r#""wgpu:1""#), "{saved}");
    // The saved copy reads back the same.
    let again = Experiment::from_source(&demo(), &saved, &Overrides::default()).unwrap();
    assert_eq!(again.training_devices(), experiment.training_devices());

    // --data-root cannot apply to generated rooms.
    let overrides = Overrides { data_root: Some(PathBuf::from("/data")), ..Overrides::default() };
    let err = Experiment::load(&demo(), &overrides).unwrap_err();
    assert!(err.to_string().contains("--data-root"), "{err}");
}

#[test]
fn a_missing_file_names_it() {
    let err = Experiment::load(Path::new("configs/none.ron"), &Overrides::default()).unwrap_err();
    assert!(err.to_string().starts_with("configs/none.ron:"), "{err}");
}

#[test]
fn a_driving_experiment_picks_its_class_map() {
    let Some(root) = common::shared_data("semantic_kitti") else { return };
    let text = |map: &str, weights: usize| {
        format!(
            r#"Experiment(
    name: "driving",
    dataset: SemanticKitti(root: "{}"{map}),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001, class_weights: Given([{}])),
    neighbors: Knn(k: 8),
)"#,
            root.display(),
            vec!["1.0"; weights].join(", ")
        )
    };
    let paper = Experiment::from_source(Path::new("d.ron"), &text(", class_map: Paper7", 7), &Overrides::default()).unwrap();
    assert_eq!(paper.classes(), 7);
    let benchmark = Experiment::from_source(Path::new("d.ron"), &text("", 19), &Overrides::default()).unwrap();
    assert_eq!(benchmark.classes(), 19);
    let err = Experiment::from_source(Path::new("d.ron"), &text(", class_map: Paper7", 19), &Overrides::default()).unwrap_err();
    assert_eq!(err.field(), Some("training.class_weights"));
    assert!(err.to_string().contains("19 weights") && err.to_string().contains("7 classes"), "{err}");
}

fn with_settings(settings: &[&str]) -> Result<Experiment, ConfigError> {
    let set = settings.iter().map(|s| s.parse().unwrap()).collect();
    Experiment::load(&demo(), &Overrides { set, ..Overrides::default() })
}

#[test]
fn set_changes_any_field_and_is_recorded() {
    let experiment = with_settings(&["training.learning_rate=0.002", "neighbors=Knn(k: 5)", "dataset.seed=99"]).unwrap();
    let spec = experiment.spec();
    assert_eq!(spec.training.learning_rate, 0.002);
    assert_eq!(spec.neighbors, pccn::geometry::NeighborWindow::Knn { k: 5 });
    assert!(matches!(spec.dataset, pccn::data::DatasetSpec::SyntheticRooms(pccn::data::SyntheticRoomsDataset { seed: 99, .. })));
    // The run's experiment.ron holds the values set.
    let saved = Experiment::from_source(Path::new("experiment.ron"), &experiment.to_ron(), &Overrides::default()).unwrap();
    assert_eq!(saved.spec(), spec);
    // An optional field takes a bare value.
    let experiment = with_settings(&["output=\"runs/elsewhere\""]).unwrap();
    assert_eq!(experiment.run_dir(), PathBuf::from("runs/elsewhere"));
}

#[test]
fn set_with_a_wrong_path_or_type_names_the_path() {
    let error = with_settings(&["training.learnig_rate=0.002"]).unwrap_err();
    assert_eq!(error.field(), Some("training.learnig_rate"));
    let message = error.to_string();
    assert!(message.contains("no field `learnig_rate`") && message.contains("learning_rate"), "{message}");
    let error = with_settings(&["training.epochs=\"ten\""]).unwrap_err();
    assert_eq!(error.field(), Some("training.epochs"));
    assert!(error.to_string().contains("--set training.epochs=\"ten\""), "{error}");
    // Set values pass the same checks as written ones.
    let error = with_settings(&["training.learning_rate=-1.0"]).unwrap_err();
    assert_eq!(error.field(), Some("training.learning_rate"), "{error}");
}
