//! Class-weighted cross entropy.

use burn::tensor::{Bool, Int, Tensor, activation};

use crate::config::ClassWeights;
use crate::nn::sum_all;

/// Mean cross entropy of `[n, c]` logits against `[n]` labels, weighted per class:
/// `sum_i w[y_i] * -log p_i(y_i) / sum_i w[y_i]` (plain mean without weights). `labelled`
/// (`[n]`, true where a point has a class) leaves out points with an ignore label; `None` when
/// every point is labelled; masked labels may hold anything, -1 by convention.
pub fn cross_entropy(
    logits: Tensor<2>,
    labels: Tensor<1, Int>,
    weights: Option<Tensor<1>>,
    labelled: Option<Tensor<1, Bool>>,
) -> Tensor<1> {
    let (sum, weight) = cross_entropy_sum(logits, labels, weights, labelled);
    sum / weight.clamp_min(1e-12)
}

/// [`cross_entropy`] before its division: `sum_i w[y_i] * -log p_i(y_i)` and `sum_i w[y_i]`
/// (both `[1]`; the second has no gradient).
pub fn cross_entropy_sum(
    logits: Tensor<2>,
    labels: Tensor<1, Int>,
    weights: Option<Tensor<1>>,
    labelled: Option<Tensor<1, Bool>>,
) -> (Tensor<1>, Tensor<1>) {
    let [n, _] = logits.dims();
    let device = logits.device();
    let log_p = activation::log_softmax(logits, 1);
    let labels = match &labelled {
        Some(mask) => labels.mask_fill(mask.clone().bool_not(), 0),
        None => labels,
    };
    let picked = log_p.gather(1, labels.clone().reshape([n, 1])).reshape([n]);
    let point_weights = match (weights, labelled) {
        (None, None) => return (sum_all(picked).neg(), Tensor::from_floats([n as f32], &device)),
        (Some(w), None) => w.gather(0, labels),
        (None, Some(mask)) => mask.float(),
        (Some(w), Some(mask)) => w.gather(0, labels) * mask.float(),
    };
    (sum_all(picked * point_weights.clone()).neg(), sum_all(point_weights))
}

/// The per-class weights an experiment asks for, from the training labels' histogram.
/// `None` for uniform weights.
pub fn class_weights(spec: &ClassWeights, histogram: &[u64]) -> Option<Vec<f32>> {
    match spec {
        ClassWeights::Uniform => None,
        ClassWeights::Given(weights) => Some(weights.clone()),
        ClassWeights::InverseLogFrequency => {
            let total: u64 = histogram.iter().sum::<u64>().max(1);
            Some(histogram.iter().map(|&c| 1.0 / (1.02 + c as f64 / total as f64).ln() as f32).collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn inverse_log_frequency_is_enets_with_c_1_02() {
        // Shares 3/4 and 1/4: weights 1 / ln(1.77) and 1 / ln(1.27).
        let weights = class_weights(&ClassWeights::InverseLogFrequency, &[300, 100]).unwrap();
        assert!((weights[0] - 1.0 / 1.77f32.ln()).abs() < 1e-5 && (weights[1] - 1.0 / 1.27f32.ln()).abs() < 1e-5, "{weights:?}");
        // A class absent from training gets the largest weight, 1 / ln(1.02).
        let absent = class_weights(&ClassWeights::InverseLogFrequency, &[10, 0]).unwrap();
        assert!((absent[1] - 1.0 / 1.02f32.ln()).abs() < 1e-3, "{absent:?}");
        assert!(class_weights(&ClassWeights::Uniform, &[1, 2]).is_none());
    }

    #[test]
    fn matches_a_hand_computed_value() {
        let device = Device::flex();
        let logits = Tensor::<2>::from_data(TensorData::new(vec![0.0f32, 0.0, 2.0, 0.0], [2, 2]), &device);
        let labels = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 1], [2]), &device);
        // -log(1/2) and -log(1 / (1 + e^2))
        let expected = [std::f32::consts::LN_2, (1.0 + 2f32.exp()).ln()];
        let plain = cross_entropy(logits.clone(), labels.clone(), None, None).into_scalar::<f32>();
        assert!((plain - (expected[0] + expected[1]) / 2.0).abs() < 1e-5);
        let w = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 3.0], [2]), &device);
        let weighted = cross_entropy(logits.clone(), labels.clone(), Some(w), None).into_scalar::<f32>();
        assert!((weighted - (expected[0] + 3.0 * expected[1]) / 4.0).abs() < 1e-5);
        // The second point carries an ignore label: only the first counts.
        let ignored = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, -1], [2]), &device);
        let mask = ignored.clone().greater_equal_elem(0);
        let masked = cross_entropy(logits, ignored, None, Some(mask)).into_scalar::<f32>();
        assert!((masked - expected[0]).abs() < 1e-5);
    }
}
