//! Point clouds for training and evaluation: labelled clouds, batches of them, and the
//! generated indoor rooms of the embedded demo.

mod indoor_classes;
mod segmentation_batch;
mod splits;
mod synthetic_rooms;

pub use indoor_classes::{INDOOR_CLASSES, IndoorClass};
pub use segmentation_batch::{SegmentationBatch, SegmentationCloud};
pub use splits::{SegmentationSplits, Split, describe_dataset, load_segmentation};
pub use synthetic_rooms::{RoomGenerator, generate_rooms};
