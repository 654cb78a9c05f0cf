//! How a segmentation dataset's prediction files are coloured, and which pictures they get.

/// How prediction files are coloured: the indoor classes' colours, or the driving palette (with
/// bird's-eye-view pictures, as in the paper's figures).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PictureStyle {
    /// S3DIS colours, PLY files only.
    Indoor,
    /// SemanticKITTI's 19-class colours; also `<name>.bev.png`: ground truth, prediction and
    /// errors from above.
    Driving,
    /// The paper's 7 driving classes, coloured apart; also `<name>.bev.png`.
    DrivingPaper7,
    /// A folder dataset's classes: 20 distinct colours, PLY files only.
    Distinct,
}

impl PictureStyle {
    /// The colour of class `c` (white for the ignore label and unknown classes).
    pub fn colour(self, c: u32) -> [u8; 3] {
        match self {
            PictureStyle::Indoor => super::indoor_palette(c),
            PictureStyle::Driving | PictureStyle::Distinct => super::class_palette(c),
            PictureStyle::DrivingPaper7 => super::paper_7_palette(c),
        }
    }

    /// Whether prediction files include a bird's-eye-view picture.
    pub fn bird_eye_view(self) -> bool {
        matches!(self, PictureStyle::Driving | PictureStyle::DrivingPaper7)
    }
}
