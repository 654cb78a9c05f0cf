//! Task metrics: the confusion matrix and what segmentation reports from it (per-class IoU,
//! mIoU, mAcc, pointAcc), classification accuracy, and scene-flow end-point error.

use serde::Serialize;

/// `counts[truth][prediction]` over the points seen so far.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfusionMatrix {
    classes: usize,
    counts: Vec<u64>,
}

impl ConfusionMatrix {
    /// An empty matrix for `classes` classes.
    pub fn new(classes: usize) -> Self {
        ConfusionMatrix { classes, counts: vec![0; classes * classes] }
    }

    /// Adds one point. Labels outside `0..classes` (an ignore label) are skipped.
    pub fn add(&mut self, truth: u32, prediction: u32) {
        let (t, p) = (truth as usize, prediction as usize);
        if t < self.classes && p < self.classes {
            self.counts[t * self.classes + p] += 1;
        }
    }

    /// Adds every point of a cloud.
    pub fn add_all(&mut self, truth: &[u32], predictions: &[u32]) {
        assert_eq!(truth.len(), predictions.len(), "one prediction per label");
        for (&t, &p) in truth.iter().zip(predictions) {
            self.add(t, p);
        }
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.classes
    }

    /// Points of class `truth` predicted as `prediction`.
    pub fn count(&self, truth: usize, prediction: usize) -> u64 {
        self.counts[truth * self.classes + prediction]
    }

    fn true_positives(&self, c: usize) -> u64 {
        self.count(c, c)
    }
    fn labelled(&self, c: usize) -> u64 {
        (0..self.classes).map(|p| self.count(c, p)).sum()
    }
    fn predicted(&self, c: usize) -> u64 {
        (0..self.classes).map(|t| self.count(t, c)).sum()
    }

    /// IoU of class `c`, `TP / (TP + FP + FN)`; `None` when the class is in neither the labels
    /// nor the predictions.
    pub fn iou(&self, c: usize) -> Option<f64> {
        let tp = self.true_positives(c);
        let union = self.labelled(c) + self.predicted(c) - tp;
        (union > 0).then(|| tp as f64 / union as f64)
    }

    /// Recall of class `c`, `TP / (TP + FN)`; `None` when no point is labelled `c`.
    pub fn recall(&self, c: usize) -> Option<f64> {
        let labelled = self.labelled(c);
        (labelled > 0).then(|| self.true_positives(c) as f64 / labelled as f64)
    }

    /// Mean IoU over the classes present in the labels or the predictions.
    pub fn mean_iou(&self) -> Option<f64> {
        mean((0..self.classes).filter_map(|c| self.iou(c)))
    }

    /// Mean IoU over every class of the class map, a class never labelled nor predicted
    /// counting 0 (as benchmark tables and the paper average); `None` before any point.
    pub fn mean_iou_all_classes(&self) -> Option<f64> {
        let total: u64 = self.counts.iter().sum();
        (total > 0 && self.classes > 0).then(|| (0..self.classes).map(|c| self.iou(c).unwrap_or(0.0)).sum::<f64>() / self.classes as f64)
    }

    /// Mean accuracy: the mean over classes present in the labels of `TP / (TP + FN)`.
    pub fn mean_accuracy(&self) -> Option<f64> {
        mean((0..self.classes).filter_map(|c| self.recall(c)))
    }

    /// Fraction of points predicted correctly.
    pub fn point_accuracy(&self) -> Option<f64> {
        let total: u64 = self.counts.iter().sum();
        let correct: u64 = (0..self.classes).map(|c| self.true_positives(c)).sum();
        (total > 0).then(|| correct as f64 / total as f64)
    }

    /// The segmentation report, with class names.
    pub fn segmentation_report(&self, names: &[impl AsRef<str>]) -> SegmentationReport {
        assert_eq!(names.len(), self.classes, "one name per class");
        SegmentationReport {
            miou: self.mean_iou(),
            miou_all_classes: self.mean_iou_all_classes(),
            macc: self.mean_accuracy(),
            point_acc: self.point_accuracy(),
            points: self.counts.iter().sum(),
            classes: (0..self.classes)
                .map(|c| ClassReport {
                    name: names[c].as_ref().to_string(),
                    iou: self.iou(c),
                    accuracy: self.recall(c),
                    labelled: self.labelled(c),
                    predicted: self.predicted(c),
                })
                .collect(),
            outside_grid: None,
            protocol: None,
        }
    }
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, count) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (count > 0).then(|| sum / count as f64)
}

/// Segmentation metrics. `None` marks a value that is undefined (no point to measure it on).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegmentationReport {
    /// Mean IoU over classes present in labels or predictions.
    pub miou: Option<f64>,
    /// Mean IoU over every class of the class map, absent classes counting 0 (what benchmark
    /// tables and the paper report).
    pub miou_all_classes: Option<f64>,
    /// Mean per-class accuracy `TP / (TP + FN)` over classes present in the labels.
    pub macc: Option<f64>,
    /// Overall point accuracy.
    pub point_acc: Option<f64>,
    /// Points evaluated.
    pub points: u64,
    /// Per class, in class order.
    pub classes: Vec<ClassReport>,
    /// Of the `points` scored, those outside the model's voxel grid (they take the prediction
    /// of the grid's nearest border cell); `None` for a model without a grid.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outside_grid: Option<u64>,
    /// The same metrics on a subset of the clouds scored (the paper's test protocol).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub protocol: Option<Box<ProtocolReport>>,
}

/// The metrics of a [`SegmentationReport`]'s subset of clouds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProtocolReport {
    /// What the subset is.
    pub description: String,
    /// Clouds in it.
    pub clouds: usize,
    /// Its metrics.
    pub report: SegmentationReport,
}

/// One class of a [`SegmentationReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassReport {
    /// The class name.
    pub name: String,
    /// IoU; `None` when the class is absent from labels and predictions.
    pub iou: Option<f64>,
    /// `TP / (TP + FN)`; `None` when no point is labelled with the class.
    pub accuracy: Option<f64>,
    /// Points labelled with the class.
    pub labelled: u64,
    /// Points predicted as the class.
    pub predicted: u64,
}

impl SegmentationReport {
    /// A readable table: one row per class, then the means.
    pub fn table(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("absent".to_string(), |v| format!("{:.2}", 100.0 * v));
        let mut out = format!("{:<12} {:>8} {:>8} {:>10} {:>10}\n", "class", "IoU %", "Acc %", "labelled", "predicted");
        for c in &self.classes {
            out += &format!("{:<12} {:>8} {:>8} {:>10} {:>10}\n", c.name, pct(c.iou), pct(c.accuracy), c.labelled, c.predicted);
        }
        out += &format!("mIoU {}  mAcc {}  pointAcc {}  ({} points)\n", pct(self.miou), pct(self.macc), pct(self.point_acc), self.points);
        out += &format!(
            "mIoU over all {} classes (absent ones count 0, as the paper's tables) {}\n",
            self.classes.len(),
            pct(self.miou_all_classes)
        );
        if let Some(outside) = self.outside_grid {
            out += &format!(
                "{outside} of the {} points lie outside the model's voxel grid (they take its nearest border cell's prediction)\n",
                self.points
            );
        }
        if let Some(protocol) = &self.protocol {
            let r = &protocol.report;
            out += &format!(
                "{} ({} clouds, {} points): mIoU {}  mAcc {}  pointAcc {}  mIoU over all {} classes {}\n",
                protocol.description,
                protocol.clouds,
                r.points,
                pct(r.miou),
                pct(r.macc),
                pct(r.point_acc),
                r.classes.len(),
                pct(r.miou_all_classes)
            );
        }
        out
    }
}

/// Overall and mean per-class accuracy of a classifier.
pub fn classification_accuracy(truth: &[u32], predictions: &[u32], classes: usize) -> (Option<f64>, Option<f64>) {
    let mut matrix = ConfusionMatrix::new(classes);
    matrix.add_all(truth, predictions);
    (matrix.point_accuracy(), matrix.mean_accuracy())
}

/// Scene-flow metrics over all points.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlowReport {
    /// Mean end-point error `|predicted - true|` in metres.
    pub epe: f64,
    /// Fraction of points with an end-point error above 10 cm.
    pub outliers_10cm: f64,
    /// Fraction of points with an end-point error above 20 cm.
    pub outliers_20cm: f64,
    /// Points evaluated.
    pub points: usize,
}

/// EPE and outlier fractions of `[n, 3]` predicted against `[n, 3]` true flow (metres).
pub fn flow_report(predicted: &[f32], truth: &[f32]) -> Option<FlowReport> {
    let mut tally = FlowTally::default();
    tally.add(predicted, truth);
    tally.report()
}

/// EPE and outlier counts summed over pairs scored one at a time, so that an evaluation holds
/// one batch of pairs, not the split.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlowTally {
    error_sum: f64,
    over_10cm: usize,
    over_20cm: usize,
    points: usize,
}

impl FlowTally {
    /// Adds `[n, 3]` predicted and true flows.
    pub fn add(&mut self, predicted: &[f32], truth: &[f32]) {
        assert_eq!(predicted.len(), truth.len(), "one predicted vector per true vector");
        for (p, t) in predicted.chunks_exact(3).zip(truth.chunks_exact(3)) {
            let error = (0..3).map(|i| ((p[i] - t[i]) as f64).powi(2)).sum::<f64>().sqrt();
            self.error_sum += error;
            self.over_10cm += usize::from(error > 0.10);
            self.over_20cm += usize::from(error > 0.20);
            self.points += 1;
        }
    }

    /// The report over everything added; `None` before any point.
    pub fn report(&self) -> Option<FlowReport> {
        (self.points > 0).then(|| {
            let n = self.points as f64;
            FlowReport {
                epe: self.error_sum / n,
                outliers_10cm: self.over_10cm as f64 / n,
                outliers_20cm: self.over_20cm as f64 / n,
                points: self.points,
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three classes, hand-computed:
    ///   truth 0: 3 points -> predicted 0, 0, 1
    ///   truth 1: 2 points -> predicted 1, 1
    ///   truth 2: none; nothing predicted 2.
    #[test]
    fn metrics_of_a_hand_computed_matrix() {
        let mut m = ConfusionMatrix::new(3);
        m.add_all(&[0, 0, 0, 1, 1], &[0, 0, 1, 1, 1]);
        // class 0: TP 2, FN 1, FP 0 -> IoU 2/3, acc 2/3; class 1: TP 2, FP 1 -> IoU 2/3, acc 1.
        assert_eq!(m.iou(0), Some(2.0 / 3.0));
        assert_eq!(m.iou(1), Some(2.0 / 3.0));
        assert_eq!(m.iou(2), None, "absent from labels and predictions");
        assert_eq!(m.recall(0), Some(2.0 / 3.0));
        assert_eq!(m.recall(1), Some(1.0));
        assert_eq!(m.mean_iou(), Some(2.0 / 3.0));
        assert!((m.mean_accuracy().unwrap() - 5.0 / 6.0).abs() < 1e-12);
        assert_eq!(m.point_accuracy(), Some(0.8));
        // Over all three classes the absent one counts 0: (2/3 + 2/3 + 0) / 3.
        assert!((m.mean_iou_all_classes().unwrap() - 4.0 / 9.0).abs() < 1e-12);
        assert_eq!(ConfusionMatrix::new(3).mean_iou_all_classes(), None);
        let report = m.segmentation_report(&["a", "b", "c"]);
        assert!(report.table().contains("over all 3 classes"));
        assert!(report.table().contains("absent"));
    }

    #[test]
    fn a_class_only_predicted_counts_in_miou_but_not_in_macc() {
        let mut m = ConfusionMatrix::new(3);
        m.add_all(&[0, 0, 1, 1], &[0, 2, 1, 1]);
        // class 0: TP 1, FN 1 -> IoU 1/2; class 1: IoU 1; class 2: TP 0, FP 1 -> IoU 0.
        assert_eq!(m.mean_iou(), Some(0.5));
        assert_eq!(m.recall(2), None);
        assert_eq!(m.mean_accuracy(), Some(0.75));
        m.add(7, 0); // an ignore label is skipped
        assert_eq!(m.point_accuracy(), Some(0.75));
    }

    #[test]
    fn flow_errors_and_outliers() {
        let truth = [0.0; 9];
        let predicted = [0.05, 0.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.3];
        let r = flow_report(&predicted, &truth).unwrap();
        assert!((r.epe - 0.5 / 3.0).abs() < 1e-6);
        assert!((r.outliers_10cm - 2.0 / 3.0).abs() < 1e-12);
        assert!((r.outliers_20cm - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(classification_accuracy(&[0, 1, 1], &[0, 1, 0], 2), (Some(2.0 / 3.0), Some(0.75)));
    }
}
