//! The 13 S3DIS classes in the order the paper (and SEGCloud) report them (their display
//! colours are `crate::viz`'s, in the same order).

/// One indoor class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndoorClass {
    /// The S3DIS annotation name.
    pub name: &'static str,
}

/// ceiling, floor, wall, beam, column, window, door, chair, table, bookcase, sofa, board, clutter.
pub const INDOOR_CLASSES: [IndoorClass; 13] = [
    IndoorClass { name: "ceiling" },
    IndoorClass { name: "floor" },
    IndoorClass { name: "wall" },
    IndoorClass { name: "beam" },
    IndoorClass { name: "column" },
    IndoorClass { name: "window" },
    IndoorClass { name: "door" },
    IndoorClass { name: "chair" },
    IndoorClass { name: "table" },
    IndoorClass { name: "bookcase" },
    IndoorClass { name: "sofa" },
    IndoorClass { name: "board" },
    IndoorClass { name: "clutter" },
];

/// Index of a class by name.
pub(crate) fn class_index(name: &str) -> usize {
    INDOOR_CLASSES.iter().position(|c| c.name == name).expect("a known indoor class")
}
