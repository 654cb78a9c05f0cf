//! A confusion matrix as a picture: one row per true class, one column per predicted class,
//! each cell the share of the row's points (normalised per true class), class names on the axes.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::{CHART_FONT, Chart, write_chart};
use crate::error::Result;
use crate::metrics::ConfusionMatrix;

/// Pixels left for the class names on the left and at the bottom.
const NAME_MARGIN: u32 = 150;
/// Pixels above the matrix for the title, and right of it.
const TOP_MARGIN: u32 = 40;
const RIGHT_MARGIN: u32 = 20;

/// A confusion matrix with its class names.
pub struct ConfusionPicture<'a> {
    matrix: &'a ConfusionMatrix,
    names: &'a [String],
}

/// Writes `<stem>.svg` and `<stem>.png`; `names` has one name per class of `matrix`.
pub fn write_confusion_picture(stem: &Path, matrix: &ConfusionMatrix, names: &[String]) -> Result<()> {
    write_chart(&ConfusionPicture { matrix, names }, stem)
}

impl ConfusionPicture<'_> {
    /// The side of one cell: the matrix is at most about 720 pixels wide.
    fn cell(&self) -> u32 {
        (720 / self.matrix.classes().max(1) as u32).clamp(12, 48)
    }

    /// Row `truth`'s share for column `prediction`; `None` for a class with no true points.
    fn share(&self, truth: usize, prediction: usize) -> Option<f64> {
        let total: u64 = (0..self.matrix.classes()).map(|p| self.matrix.count(truth, p)).sum();
        (total > 0).then(|| self.matrix.count(truth, prediction) as f64 / total as f64)
    }

    fn name(&self, class: usize) -> String {
        self.names.get(class).cloned().unwrap_or_else(|| format!("class {class}"))
    }
}

/// White for 0 to dark blue for 1.
fn shade(share: f64) -> RGBColor {
    let mix = |from: f64, to: f64| (from + (to - from) * share.clamp(0.0, 1.0)).round() as u8;
    RGBColor(mix(255.0, 8.0), mix(255.0, 48.0), mix(255.0, 107.0))
}

impl Chart for ConfusionPicture<'_> {
    fn size(&self) -> (u32, u32) {
        let side = self.cell() * self.matrix.classes() as u32;
        (NAME_MARGIN + side + RIGHT_MARGIN, TOP_MARGIN + side + NAME_MARGIN)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> std::result::Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(err)?;
        let (n, cell) = (self.matrix.classes(), self.cell() as i32);
        let (left, top) = (NAME_MARGIN as i32, TOP_MARGIN as i32);
        let font = |size: u32| (CHART_FONT, size).into_font();
        let title = "confusion matrix: share of each true class's points (rows) predicted as each class (columns)";
        area.draw(&Text::new(title, (10, 12), font(14))).map_err(err)?;
        let label_size = (cell as u32 * 2 / 3).clamp(9, 14);
        let write_values = n <= 20;
        for truth in 0..n {
            let y = top + truth as i32 * cell;
            for prediction in 0..n {
                let x = left + prediction as i32 * cell;
                let share = self.share(truth, prediction);
                let colour = share.map_or(RGBColor(235, 235, 235), shade);
                area.draw(&Rectangle::new([(x, y), (x + cell, y + cell)], colour.filled())).map_err(err)?;
                if let (true, Some(v)) = (write_values, share) {
                    let ink = if v > 0.5 { WHITE } else { BLACK };
                    let style = font(label_size - 2).color(&ink).pos(Pos::new(HPos::Center, VPos::Center));
                    area.draw(&Text::new(format!("{:.0}", 100.0 * v), (x + cell / 2, y + cell / 2), style)).map_err(err)?;
                }
            }
            let style = font(label_size).color(&BLACK).pos(Pos::new(HPos::Right, VPos::Center));
            area.draw(&Text::new(self.name(truth), (left - 6, y + cell / 2), style)).map_err(err)?;
        }
        let bottom = top + n as i32 * cell;
        for prediction in 0..n {
            let x = left + prediction as i32 * cell + cell / 2;
            let style = font(label_size).transform(FontTransform::Rotate270).color(&BLACK).pos(Pos::new(HPos::Right, VPos::Center));
            area.draw(&Text::new(self.name(prediction), (x, bottom + 6), style)).map_err(err)?;
        }
        area.draw(&Rectangle::new([(left, top), (left + n as i32 * cell, bottom)], BLACK.mix(0.5))).map_err(err)?;
        let caption = font(13).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Bottom));
        area.draw(&Text::new("predicted class", (left + n as i32 * cell / 2, bottom + NAME_MARGIN as i32 - 6), caption)).map_err(err)?;
        let caption = font(13).transform(FontTransform::Rotate270).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Top));
        area.draw(&Text::new("true class", (6, top + n as i32 * cell / 2), caption)).map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_normalised_and_every_class_is_named() {
        if let Err(why) = crate::viz::chart::chart_font() {
            eprintln!("skipped: {why}");
            return;
        }
        let mut matrix = ConfusionMatrix::new(3);
        matrix.add_all(&[0, 0, 0, 1, 1], &[0, 0, 1, 1, 1]);
        let names: Vec<String> = ["floor", "chair", "absent"].map(String::from).to_vec();
        let picture = ConfusionPicture { matrix: &matrix, names: &names };
        assert_eq!(picture.share(0, 0), Some(2.0 / 3.0));
        assert_eq!(picture.share(1, 1), Some(1.0));
        assert_eq!(picture.share(2, 0), None, "no true points of class 2");
        let dir = std::env::temp_dir().join(format!("pccn-confusion-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_confusion_picture(&dir.join("confusion"), &matrix, &names).unwrap();
        let svg = std::fs::read_to_string(dir.join("confusion.svg")).unwrap();
        for text in ["floor", "chair", "absent", "67", "100"] {
            assert!(svg.contains(text), "the SVG shows {text}");
        }
        assert_eq!(&std::fs::read(dir.join("confusion.png")).unwrap()[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).ok();
    }
}
