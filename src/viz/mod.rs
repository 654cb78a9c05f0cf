//! Bird's-eye-view pictures of point clouds, like the paper's figures: x to the right, y up,
//! z used only to draw higher points over lower ones; and charts (training curves, confusion
//! matrices) drawn with plotters.
//!
//! A [`BevView`] maps metres to pixels, [`render_points`] draws coloured points into an
//! [`RgbImage`], the figure functions build the paper-style pictures (segmentation panels,
//! flow fields, frame overlays), and [`write_png`] saves them.
//!
//! ```
//! use pccn::viz::{BevView, class_palette, render_points, segmentation_figure};
//!
//! let positions = [0.0, 0.0, 0.0, 4.0, 2.0, 0.5];
//! let view = BevView::fit(&positions, 100);
//! assert_eq!(view.size(), (100, 50));
//! let image = render_points(&view, &positions, &[[255, 0, 0], [0, 255, 0]], 2);
//! assert_eq!(image.get(99, 0), Some([0, 255, 0]));
//! let figure = segmentation_figure(&positions, &[0, 1], &[0, 2], &class_palette, None, 100);
//! assert_eq!(figure.height, 50);
//! ```

mod bev_view;
mod chart;
mod colour;
mod confusion_picture;
mod draw;
mod figures;
mod image;
mod picture_style;
mod png_file;
mod training_curves;
mod viewer_page;

pub use bev_view::BevView;
pub use chart::{CHART_FONT, Chart, chart_font, write_chart};
pub use colour::{class_palette, flow_colour, indoor_palette, max_flow_magnitude, paper_7_palette};
pub use confusion_picture::{ConfusionPicture, write_confusion_picture};
pub use draw::{BACKGROUND, render_points};
pub use figures::{
    CORRECT_COLOUR, IGNORED_COLOUR, NO_FLOW_COLOUR, TARGET_COLOUR, WARPED_COLOUR, WRONG_COLOUR, flow_figure, overlay_figure,
    segmentation_figure,
};
pub use image::{GAP_COLOUR, RgbImage};
pub use picture_style::PictureStyle;
pub use png_file::{encode_png, write_png};
pub use training_curves::{TrainingCurves, write_training_curves};
pub use viewer_page::{MAX_SHOWN_POINTS, ViewerCloud, ViewerPage, WholeCloud};
