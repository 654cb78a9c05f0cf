//! Experiment files that start from another (`base: "..."`): fields merged struct by struct, a
//! chain of bases, and the errors: a cycle, a missing base, and a misspelt field, each naming
//! the file and line of the override and the base it starts from.

mod common;

use std::path::{Path, PathBuf};

use common::temp_dir;
use pccn::data::DatasetSpec;
use pccn::experiment::{Experiment, Overrides};
use pccn::geometry::NeighborWindow;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn load(path: &Path) -> Result<Experiment, String> {
    Experiment::load_without_data(path, &Overrides::default()).map_err(|e| e.to_string())
}

#[test]
fn a_file_on_a_base_is_the_base_with_its_fields_merged_in() {
    let dir = temp_dir("inherit-merge");
    let demo = load(Path::new("configs/demo.ron")).unwrap();
    let child = write(
        &dir,
        "short.ron",
        r#"// The demo, shorter, on other rooms.
Experiment(
    base: "demo",   // looked up like --config
    name: "demo_short",
    dataset: SyntheticRooms(seed: 9), // the same variant: merged, the other fields kept
    training: (epochs: 3, schedule: Constant),
    neighbors: Radius(radius: 0.5, max_neighbors: 16), // another variant: replaced
)
"#,
    );
    let short = load(&child).unwrap();
    assert_eq!(short.bases(), [PathBuf::from("configs/demo.ron")]);
    let mut expected = demo.spec().clone();
    expected.name = "demo_short".into();
    expected.training.epochs = 3;
    expected.training.schedule = pccn::config::LrSchedule::Constant;
    expected.neighbors = NeighborWindow::Radius { radius: 0.5, max_neighbors: 16 };
    let DatasetSpec::SyntheticRooms(rooms) = &mut expected.dataset else { panic!("the demo's rooms") };
    rooms.seed = 9;
    assert_eq!(short.spec(), &expected);
    // The run's experiment.ron is the experiment in full, without a base.
    let written = short.to_ron();
    assert!(!written.contains("base") && written.contains("points_per_room: 4096"), "{written}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bases_chain_and_the_nearest_wins() {
    let dir = temp_dir("inherit-chain");
    let a = write(&dir, "a.ron", &std::fs::read_to_string("configs/demo.ron").unwrap());
    let b = write(&dir, "b.ron", &format!("Experiment(base: {:?}, training: (epochs: 5, batch_size: 4))", a.display().to_string()));
    let c = write(&dir, "c.ron", &format!("Experiment(training: (epochs: 2), base: {:?})", b.display().to_string()));
    let resolved = load(&c).unwrap();
    assert_eq!((resolved.spec().training.epochs, resolved.spec().training.batch_size), (2, 4));
    assert_eq!(resolved.spec().training.learning_rate, 0.01, "from the first file");
    assert_eq!(resolved.bases(), [b, a]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_cycle_and_a_missing_base_are_errors_at_the_base_field() {
    let dir = temp_dir("inherit-errors");
    let a_path = dir.join("a.ron");
    let b = write(&dir, "b.ron", &format!("Experiment(\n    base: {:?},\n)", a_path.display().to_string()));
    let a = write(&dir, "a.ron", &format!("Experiment(\n    name: \"a\",\n    base: {:?},\n)", b.display().to_string()));
    // Found at the base field that closes the loop, naming the files round it.
    let error = load(&a).unwrap_err();
    assert!(error.contains(&format!("{}:2:11: base:", b.display())) && error.contains("cycle"), "{error}");
    assert!(error.contains(&format!("{} -> {} -> {}", a.display(), b.display(), a.display())), "{error}");

    let missing = write(&dir, "missing.ron", "Experiment(\n  base: \"no_such_experiment\",\n)");
    let error = load(&missing).unwrap_err();
    assert!(error.contains(&format!("{}:2:9: base:", missing.display())) && error.contains("no experiment file"), "{error}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_misspelt_field_names_the_overrides_line_and_the_base() {
    let dir = temp_dir("inherit-typo");
    let child = write(&dir, "typo.ron", "Experiment(\n    base: \"demo\",\n    training: (\n        epocs: 3,\n    ),\n)\n");
    let error = load(&child).unwrap_err();
    assert!(error.contains(&format!("{}:4:", child.display())), "the line of the typo: {error}");
    assert!(error.contains("epocs") && error.contains("configs/demo.ron"), "{error}");
    std::fs::remove_dir_all(&dir).ok();
}
