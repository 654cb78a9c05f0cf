//! Progress bars over the files, and over the blocks of a large cloud.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over the blocks of one cloud.
pub(super) fn block_bar(blocks: usize) -> ProgressBar {
    let bar = ProgressBar::new(blocks as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} blocks  {elapsed} (eta {eta})  {wide_msg}").expect("valid template"));
    bar
}

/// A bar over the files (hidden for one file or `--quiet`).
pub(super) fn progress_bar(files: usize, quiet: bool) -> ProgressBar {
    if quiet || files < 2 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(files as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} files  {elapsed} (eta {eta})  {wide_msg}").expect("valid template"));
    bar
}
