//! The learning rate of each epoch.

use crate::config::LrSchedule;

/// The learning rate for `epoch` (0-based) of `epochs`, starting from `initial`.
pub fn learning_rate(schedule: &LrSchedule, initial: f64, epoch: usize, epochs: usize) -> f64 {
    match *schedule {
        LrSchedule::Constant => initial,
        LrSchedule::Step { every, gamma } => initial * gamma.powi((epoch / every.max(1)) as i32),
        LrSchedule::Cosine { min_learning_rate } => {
            let progress = if epochs > 1 { epoch as f64 / (epochs - 1) as f64 } else { 0.0 };
            min_learning_rate + 0.5 * (initial - min_learning_rate) * (1.0 + (std::f64::consts::PI * progress).cos())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedules() {
        assert_eq!(learning_rate(&LrSchedule::Constant, 0.1, 5, 10), 0.1);
        let step = LrSchedule::Step { every: 2, gamma: 0.5 };
        assert_eq!([0, 1, 2, 5].map(|e| learning_rate(&step, 1.0, e, 10)), [1.0, 1.0, 0.5, 0.25]);
        let cosine = LrSchedule::Cosine { min_learning_rate: 0.0 };
        assert!((learning_rate(&cosine, 1.0, 0, 5) - 1.0).abs() < 1e-12);
        assert!((learning_rate(&cosine, 1.0, 2, 5) - 0.5).abs() < 1e-12);
        assert!(learning_rate(&cosine, 1.0, 4, 5).abs() < 1e-12);
    }
}
