//! A box of the sensor frame that crops scans and sets the 3D-FCN's grid.

use serde::{Deserialize, Serialize};

/// An axis-aligned box in the sensor frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CropBox {
    /// x in [-80, 80] (forward), y in [-40, 40] (left), z in [-3.2, 3.2] m: the
    /// 160 m x 80 m x 6.4 m box the paper gives for its 3D-FCN's occupancy grid, centred on the
    /// sensor (the paper does not say where the car sits in it; centred is our choice, as is
    /// cropping the point networks' training scans to it).
    PaperCrop,
    /// Any box, `(min, max)` per axis.
    Box {
        /// `(min, max)` forward, metres.
        x: (f32, f32),
        /// `(min, max)` to the left, metres.
        y: (f32, f32),
        /// `(min, max)` up, metres.
        z: (f32, f32),
    },
}

impl CropBox {
    /// `(min, max)` per axis.
    pub fn bounds(&self) -> [(f32, f32); 3] {
        match *self {
            CropBox::PaperCrop => [(-80.0, 80.0), (-40.0, 40.0), (-3.2, 3.2)],
            CropBox::Box { x, y, z } => [x, y, z],
        }
    }

    /// Whether `p` lies inside (bounds included).
    pub fn contains(&self, p: &[f32]) -> bool {
        self.bounds().iter().zip(p).all(|((lo, hi), v)| v >= lo && v <= hi)
    }
}
