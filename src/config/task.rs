//! What a network computes.

/// What a network computes, and so which datasets it can train on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// A class per point.
    Segmentation,
    /// A class per shape.
    Classification,
    /// A motion vector per point of the first of two frames.
    Flow,
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Task::Segmentation => "segmentation",
            Task::Classification => "classification",
            Task::Flow => "flow",
        })
    }
}
