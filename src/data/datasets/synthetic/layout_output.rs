//! What every synthetic layout writer shares: a fresh output folder, the summary of what was
//! written, and the numbers as KITTI's text files print them.

use std::path::Path;

use crate::error::{PccnError, Result};

/// What a run wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SynthSummary {
    /// Scans or rooms.
    pub clouds: usize,
    /// Points in all of them.
    pub points: u64,
    /// Files written.
    pub files: usize,
    /// Bytes written.
    pub bytes: u64,
    /// Clouds per folder (`sequences/NN`, `Area_k`), in order.
    pub folders: Vec<(String, usize)>,
}

impl SynthSummary {
    pub(super) fn add_file(&mut self, bytes: usize) {
        self.files += 1;
        self.bytes += bytes as u64;
    }
}

/// Creates `out` if needed; refuses a folder that already holds anything, so a run never mixes
/// with or overwrites other data.
pub(super) fn prepare_out(out: &Path) -> Result<()> {
    match std::fs::read_dir(out) {
        Ok(mut entries) => {
            if entries.next().is_some() {
                return Err(PccnError::format(
                    out,
                    "is not empty: synth writes only into a new or empty folder (remove it or choose another --out)",
                ));
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(PccnError::io(out, e)),
    }
    create_dir(out)
}

pub(super) fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| PccnError::io(dir, e))
}

/// `total` split into `parts` counts as even as possible, the first ones taking one more.
pub(super) fn spread(total: usize, parts: usize) -> Vec<usize> {
    (0..parts).map(|i| total / parts + usize::from(i < total % parts)).collect()
}

/// `v` as C's `%.{digits}e` writes it (`1.000000e+00`), as the KITTI text files hold numbers.
pub(super) fn sci(v: f64, digits: usize) -> String {
    let text = format!("{v:.digits$e}");
    let (mantissa, exponent) = text.split_once('e').expect("an exponent");
    let exponent: i32 = exponent.parse().expect("an integer exponent");
    format!("{mantissa}e{}{:02}", if exponent < 0 { '-' } else { '+' }, exponent.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kitti_numbers_and_spreads() {
        assert_eq!(sci(1.0, 6), "1.000000e+00");
        assert_eq!(sci(-0.0123, 6), "-1.230000e-02");
        assert_eq!(sci(0.0, 12), "0.000000000000e+00");
        assert_eq!(spread(40, 11), vec![4, 4, 4, 4, 4, 4, 4, 3, 3, 3, 3]);
        assert_eq!(spread(3, 2), vec![2, 1]);
        assert_eq!(spread(1, 3), vec![1, 0, 0]);
    }
}
