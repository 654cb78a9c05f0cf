//! Where two experiments differ, for messages: "training.epochs: 28 there, 40 here".

use std::fmt;

use super::checked::Experiment;
use super::experiment_file::ExperimentFile;

/// The first field in which two experiments differ.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Difference {
    /// The field's dotted path (`training.epochs`, `model.kernel_hidden`); empty when the
    /// values differ but print the same.
    pub field: String,
    /// Its value in the first experiment, as RON.
    pub first: String,
    /// Its value in the second.
    pub second: String,
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() && self.first == self.second {
            return f.write_str("the experiments differ in a value that prints the same");
        }
        let field = if self.field.is_empty() { "the experiment" } else { &self.field };
        write!(f, "{field} is {} there and {} here", self.first, self.second)
    }
}

/// Where `first` and `second` first differ, in the order of the experiment file; `None` when
/// they train the same: every field equal except the run folder (`output`), which says where a
/// run is kept, not what it trains.
pub fn first_difference(first: &Experiment, second: &Experiment) -> Option<Difference> {
    let without_output = |e: &Experiment| ExperimentFile { output: None, ..e.spec().clone() };
    let (a, b) = (without_output(first), without_output(second));
    if a == b {
        return None;
    }
    let (a, b) = (fields(&pretty(&a)), fields(&pretty(&b)));
    let found = (0..a.len().max(b.len())).find_map(|i| {
        let missing = || (String::new(), "(absent)".to_string());
        let (x, y) = (a.get(i).cloned().unwrap_or_else(missing), b.get(i).cloned().unwrap_or_else(missing));
        (x != y).then(|| {
            let field = if x.0.is_empty() { y.0.clone() } else { x.0.clone() };
            Difference { field, first: x.1, second: y.1 }
        })
    });
    Some(found.unwrap_or(Difference { field: String::new(), first: String::new(), second: String::new() }))
}

fn pretty(spec: &ExperimentFile) -> String {
    ron::ser::to_string_pretty(spec, ron::ser::PrettyConfig::new()).expect("experiment serialises")
}

/// Every line of pretty-printed RON as `(dotted field path, value)`: `training: (` then
/// `epochs: 28,` gives `("training.epochs", "28")`; an array's elements take the array's path;
/// a line that opens a variant gives its name (`("dataset", "SyntheticRooms")`).
fn fields(text: &str) -> Vec<(String, String)> {
    let mut open: Vec<String> = Vec::new();
    let mut found = Vec::new();
    for line in text.lines() {
        let line = line.trim().trim_end_matches(',');
        if line.is_empty() {
            continue;
        }
        if line.starts_with([')', ']', '}']) {
            open.pop();
            continue;
        }
        let (key, value) = match line.split_once(": ") {
            Some((key, value)) if !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => (key, value),
            _ => ("", line),
        };
        let path: Vec<&str> = open.iter().map(String::as_str).chain([key]).filter(|k| !k.is_empty()).collect();
        found.push((path.join("."), value.trim_end_matches(['(', '[', '{']).to_string()));
        if line.ends_with(['(', '[', '{']) {
            open.push(key.to_string());
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::experiment::Overrides;

    const TEXT: &str = r#"Experiment(
    name: "t",
    dataset: SyntheticRooms(train_rooms: 4, val_rooms: 2, test_rooms: 2, points_per_room: 384, seed: 3),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 2, learning_rate: 0.01),
    neighbors: Knn(k: 8),
)"#;

    fn experiment(text: &str, overrides: &Overrides) -> Experiment {
        Experiment::from_source(Path::new("t.ron"), text, overrides).unwrap()
    }

    #[test]
    fn the_same_experiment_in_another_folder_is_no_difference() {
        let a = experiment(TEXT, &Overrides::default());
        let b = experiment(TEXT, &Overrides { output: Some("elsewhere".into()), ..Overrides::default() });
        assert_eq!(first_difference(&a, &b), None);
        // Written out and read back, as a checkpoint keeps it: still the same.
        let saved = experiment(&a.to_ron(), &Overrides::default());
        assert_eq!(first_difference(&saved, &b), None);
    }

    #[test]
    fn names_the_first_field_that_differs() {
        let a = experiment(TEXT, &Overrides::default());
        let longer = experiment(TEXT, &Overrides { epochs: Some(3), ..Overrides::default() });
        let d = first_difference(&a, &longer).unwrap();
        assert_eq!(d, Difference { field: "training.epochs".into(), first: "1".into(), second: "3".into() });
        assert_eq!(d.to_string(), "training.epochs is 1 there and 3 here");

        let wider = experiment(&TEXT.replace("kernel_hidden: [8]", "kernel_hidden: [16]"), &Overrides::default());
        assert_eq!(first_difference(&a, &wider).unwrap().field, "model.kernel_hidden");
        let radius = experiment(&TEXT.replace("Knn(k: 8)", "Radius(radius: 0.3, max_neighbors: 8)"), &Overrides::default());
        let d = first_difference(&a, &radius).unwrap();
        assert_eq!((d.field.as_str(), d.first.as_str(), d.second.as_str()), ("neighbors", "Knn", "Radius"));
    }

    #[test]
    fn fields_follow_the_nesting() {
        let text =
            "(\n    a: 1,\n    b: (\n        c: Some(\"x: y\"),\n        d: [\n            2,\n        ],\n    ),\n    e: (1.0, 1.0),\n)";
        let found = fields(text);
        let pairs: Vec<(&str, &str)> = found.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        assert_eq!(pairs, [("", ""), ("a", "1"), ("b", ""), ("b.c", "Some(\"x: y\")"), ("b.d", ""), ("b.d", "2"), ("e", "(1.0, 1.0)")]);
    }
}
