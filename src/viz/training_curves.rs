//! `curves.svg` / `curves.png` in a run folder: the training loss, the learning rate and every
//! validation metric per epoch.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::chart::{CHART_FONT, Chart, write_chart};
use crate::checkpoint::EpochRecord;
use crate::error::Result;

/// Colours of the validation metrics' lines, in the metrics' (alphabetical) order.
const LINE_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The curves of a run's epochs so far.
pub struct TrainingCurves<'a> {
    history: &'a [EpochRecord],
}

/// Writes `run_dir/curves.svg` and `run_dir/curves.png` for `history` (one record per epoch).
pub fn write_training_curves(run_dir: &Path, history: &[EpochRecord]) -> Result<()> {
    write_chart(&TrainingCurves { history }, &run_dir.join("curves"))
}

impl TrainingCurves<'_> {
    fn has_validation(&self) -> bool {
        self.history.iter().any(|r| !r.validation.is_empty())
    }
}

impl Chart for TrainingCurves<'_> {
    fn size(&self) -> (u32, u32) {
        (if self.has_validation() { 1200 } else { 800 }, 360)
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> std::result::Result<(), String> {
        area.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = area.split_evenly((1, if self.has_validation() { 3 } else { 2 }));
        let epoch = |r: &EpochRecord| r.epoch as f64;
        let loss: Vec<(f64, f64)> = self.history.iter().map(|r| (epoch(r), r.train_loss)).collect();
        let rate: Vec<(f64, f64)> = self.history.iter().map(|r| (epoch(r), r.learning_rate)).collect();
        panel(&panels[0], "training loss", &[("loss", loss)], false)?;
        panel(&panels[1], "learning rate", &[("learning rate", rate)], false)?;
        if self.has_validation() {
            let mut names: Vec<&String> = self.history.iter().flat_map(|r| r.validation.keys()).collect();
            names.sort();
            names.dedup();
            let lines: Vec<(&str, Vec<(f64, f64)>)> = names
                .iter()
                .map(|name| (name.as_str(), self.history.iter().filter_map(|r| r.validation.get(*name).map(|v| (epoch(r), *v))).collect()))
                .collect();
            // From zero, so that the legend in the lower right corner stays clear of the lines.
            panel(&panels[2], "validation", &lines, true)?;
        }
        Ok(())
    }
}

/// One panel: a line per named series of `(epoch, value)` points, with a legend when there
/// are several; the value axis starts at zero when `from_zero` and no value is negative.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[(&str, Vec<(f64, f64)>)],
    from_zero: bool,
) -> std::result::Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let points = lines.iter().flat_map(|(_, l)| l.iter());
    let (mut x_max, mut y_min, mut y_max) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points.filter(|(_, y)| y.is_finite()) {
        x_max = x_max.max(x);
        y_min = y_min.min(y);
        y_max = y_max.max(y);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if from_zero && y_min >= 0.0 {
        y_min = 0.0;
    }
    let pad = ((y_max - y_min) * 0.05).max(y_max.abs() * 1e-3).max(1e-12);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (CHART_FONT, 18))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(64)
        .build_cartesian_2d(0.5..x_max + 0.5, (y_min - pad)..(y_max + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .label_style((CHART_FONT, 12))
        .y_label_formatter(&|v| short_number(*v))
        .x_labels((x_max as usize).clamp(2, 10))
        .x_label_formatter(&|v| if v.fract() == 0.0 { format!("{v:.0}") } else { String::new() })
        .draw()
        .map_err(err)?;
    for (i, (name, line)) in lines.iter().enumerate() {
        let colour = LINE_COLOURS[i % LINE_COLOURS.len()];
        let finite: Vec<(f64, f64)> = line.iter().copied().filter(|(_, y)| y.is_finite()).collect();
        chart
            .draw_series(LineSeries::new(finite.clone(), colour.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        chart.draw_series(finite.iter().map(|&p| Circle::new(p, 2, colour.filled()))).map_err(err)?;
    }
    if lines.len() > 1 {
        chart
            .configure_series_labels()
            .label_font((CHART_FONT, 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// `v` with three significant digits, in scientific notation when small or large.
fn short_number(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-2 || v.abs() >= 1e4) { format!("{v:.1e}") } else { format!("{v:.3}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: usize, loss: f64, miou: Option<f64>) -> EpochRecord {
        EpochRecord {
            epoch,
            step: epoch * 10,
            learning_rate: 0.01 / epoch as f64,
            train_loss: loss,
            validation: miou.map(|v| [("val_miou".to_string(), v), ("val_macc".to_string(), v + 0.1)].into()).unwrap_or_default(),
            seconds: 1.0,
            points_per_second: 1.0,
            data_wait: 0.0,
        }
    }

    #[test]
    fn curves_are_written_as_svg_and_png_with_every_metric() {
        if let Err(why) = crate::viz::chart::chart_font() {
            eprintln!("skipped: {why}");
            return;
        }
        let dir = std::env::temp_dir().join(format!("pccn-curves-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let history = [record(1, 2.0, Some(0.1)), record(2, 1.0, Some(0.3)), record(3, f64::NAN, Some(0.4))];
        write_training_curves(&dir, &history).unwrap();
        let svg = std::fs::read_to_string(dir.join("curves.svg")).unwrap();
        for text in ["training loss", "learning rate", "validation", "val_miou", "val_macc", "epoch"] {
            assert!(svg.contains(text), "the SVG names {text}");
        }
        let png = std::fs::read(dir.join("curves.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1200, "three panels wide");
        // Without validation: two panels; a run of one epoch draws too.
        write_training_curves(&dir, &[record(1, 0.5, None)]).unwrap();
        let png = std::fs::read(dir.join("curves.png")).unwrap();
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 800);
        std::fs::remove_dir_all(&dir).ok();
    }
}
