//! The 13 S3DIS classes in the order the paper (and SEGCloud) report them.

/// One indoor class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndoorClass {
    /// The S3DIS annotation name.
    pub name: &'static str,
    /// A display colour for coloured point clouds (sRGB, 0-255).
    pub colour: [u8; 3],
}

/// ceiling, floor, wall, beam, column, window, door, chair, table, bookcase, sofa, board, clutter.
pub const INDOOR_CLASSES: [IndoorClass; 13] = [
    IndoorClass { name: "ceiling", colour: [0, 255, 0] },
    IndoorClass { name: "floor", colour: [0, 0, 255] },
    IndoorClass { name: "wall", colour: [0, 255, 255] },
    IndoorClass { name: "beam", colour: [255, 255, 0] },
    IndoorClass { name: "column", colour: [255, 0, 255] },
    IndoorClass { name: "window", colour: [100, 100, 255] },
    IndoorClass { name: "door", colour: [200, 200, 100] },
    IndoorClass { name: "chair", colour: [255, 0, 0] },
    IndoorClass { name: "table", colour: [170, 120, 200] },
    IndoorClass { name: "bookcase", colour: [10, 200, 100] },
    IndoorClass { name: "sofa", colour: [200, 100, 100] },
    IndoorClass { name: "board", colour: [200, 200, 200] },
    IndoorClass { name: "clutter", colour: [50, 50, 50] },
];

/// Index of a class by name.
pub(crate) fn class_index(name: &str) -> usize {
    INDOOR_CLASSES.iter().position(|c| c.name == name).expect("a known indoor class")
}
