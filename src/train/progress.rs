//! Progress: indicatif bars on a terminal, one plain line per epoch otherwise (CI, log files).

use std::io::IsTerminal;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// Reports training progress.
pub struct Progress {
    bars: Option<(MultiProgress, ProgressBar, ProgressBar)>,
    quiet: bool,
}

impl Progress {
    /// Bars when stderr is a terminal, plain lines otherwise, nothing when `quiet`.
    pub fn new(epochs: usize, start_epoch: usize, quiet: bool) -> Self {
        if quiet || !std::io::stderr().is_terminal() {
            return Progress { bars: None, quiet };
        }
        let multi = MultiProgress::new();
        let epoch_bar = multi.add(ProgressBar::new(epochs as u64));
        epoch_bar.set_style(ProgressStyle::with_template("epoch {pos}/{len} [{bar:30}] {elapsed_precise} eta {eta} {msg}").unwrap());
        epoch_bar.set_position(start_epoch as u64);
        epoch_bar.enable_steady_tick(std::time::Duration::from_secs(1));
        let batch_bar = multi.add(ProgressBar::new(0));
        batch_bar.set_style(ProgressStyle::with_template("batch {pos}/{len} [{bar:30}] {msg}").unwrap());
        Progress { bars: Some((multi, epoch_bar, batch_bar)), quiet }
    }

    /// A new epoch of `batches` batches begins.
    pub fn start_epoch(&self, batches: usize) {
        if let Some((_, _, batch)) = &self.bars {
            batch.reset();
            batch.set_length(batches as u64);
        }
    }

    /// One batch done, with the running loss and throughput.
    pub fn batch(&self, running_loss: f64, points_per_second: f64) {
        if let Some((_, _, batch)) = &self.bars {
            batch.inc(1);
            batch.set_message(format!("loss {running_loss:.4}  {points_per_second:.0} points/s"));
        }
    }

    /// An epoch finished: `line` summarises it.
    pub fn end_epoch(&self, line: &str) {
        match &self.bars {
            Some((multi, epoch, _)) => {
                epoch.inc(1);
                epoch.set_message(line.to_string());
                let _ = multi.println(line);
            }
            None if !self.quiet => eprintln!("{line}"),
            None => {}
        }
    }

    /// Training is over.
    pub fn finish(&self) {
        if let Some((_, epoch, batch)) = &self.bars {
            batch.finish_and_clear();
            epoch.finish();
        }
    }

    /// A message between the bars.
    pub fn println(&self, line: &str) {
        match &self.bars {
            Some((multi, _, _)) => {
                let _ = multi.println(line);
            }
            None if !self.quiet => eprintln!("{line}"),
            None => {}
        }
    }
}
