//! The parts of a dataset (training, validation, test), and drawing from them.

use serde::{Deserialize, Serialize};

/// Which part of a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// What the model is fitted on.
    Train,
    /// What is scored after every epoch (and picks the best checkpoint).
    Val,
    /// Held out for the final report.
    #[default]
    Test,
}

/// `take` distinct indices of `0..n` drawn from `seed` (all of them, in order, when `take >= n`).
pub(crate) fn sample_indices(n: usize, take: usize, seed: u64) -> Vec<usize> {
    if take >= n {
        return (0..n).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = crate::rng::SplitMix64::new(seed);
    for i in 0..take {
        order.swap(i, i + rng.below(n - i));
    }
    order.truncate(take);
    order
}
