//! Which checkpoint is the best: the validation score compared with the best so far.

use crate::checkpoint::BestRecord;

/// Whether `value` beats `best` (`higher`: higher is better, as for mIoU; lower for an error
/// such as EPE). The first score always does.
pub(super) fn is_better(best: Option<&BestRecord>, value: f64, higher: bool) -> bool {
    match best {
        None => true,
        Some(best) if higher => value > best.value,
        Some(best) => value < best.value,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_score_wins_then_only_a_better_one() {
        let best = BestRecord { checkpoint: "epoch-0001".into(), metric: "val_miou".into(), value: 0.5, epoch: 1 };
        assert!(is_better(None, 0.1, true));
        assert!(is_better(Some(&best), 0.6, true) && !is_better(Some(&best), 0.5, true));
        assert!(is_better(Some(&best), 0.4, false) && !is_better(Some(&best), 0.5, false));
    }
}
