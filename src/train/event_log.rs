//! A run's TensorBoard event file, `events.out.tfevents.pccn` in the run folder, so that
//! `tensorboard --logdir checkpoints` shows the runs side by side: the loss of every step, and
//! at the end of every epoch its mean loss, learning rate, speed, data wait and validation
//! metrics (per-class IoU too).
//!
//! Every event is one framed record, appended as it happens: a run killed at any moment leaves
//! a file that reads up to its last whole record. A resumed run first cuts the file back to the
//! events of the steps its checkpoint holds (the killed run may have logged steps past it, and
//! a torn last record), so no step is logged twice.

use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{PccnError, Result};
use crate::io::{Event, FILE_VERSION, encode_record, read_records};

/// The event file's name in the run folder (TensorBoard reads every `*tfevents*` file).
pub const EVENT_FILE: &str = "events.out.tfevents.pccn";

/// The event file, open for appending.
pub struct EventLog {
    file: File,
    path: PathBuf,
}

impl EventLog {
    /// Opens `run_dir`'s event file, keeping the events of steps up to `kept_step` (a fresh run:
    /// 0, so only the version line), and appends after them.
    ///
    /// # Errors
    /// The file cannot be read, cut or written (naming it).
    pub fn open(run_dir: &Path, kept_step: usize) -> Result<Self> {
        let path = run_dir.join(EVENT_FILE);
        let kept_bytes = match std::fs::read(&path) {
            Ok(bytes) => kept_prefix(&bytes, kept_step),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(e) => return Err(PccnError::io(&path, e)),
        };
        let io = |e| PccnError::io(&path, e);
        let mut file = OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(io)?;
        file.set_len(kept_bytes as u64).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        let mut log = EventLog { file, path };
        if kept_bytes == 0 {
            log.append(&Event { wall_time: now(), step: 0, file_version: Some(FILE_VERSION.to_string()), scalars: vec![] })?;
        }
        Ok(log)
    }

    /// Logs `scalars` (`(tag, value)`) at `step`.
    ///
    /// # Errors
    /// The file cannot be written (naming it).
    pub fn scalars(&mut self, step: usize, scalars: &[(String, f64)]) -> Result<()> {
        let scalars = scalars.iter().map(|(tag, v)| (tag.clone(), *v as f32)).collect();
        self.append(&Event { wall_time: now(), step: step as i64, file_version: None, scalars })
    }

    fn append(&mut self, event: &Event) -> Result<()> {
        self.file.write_all(&encode_record(&event.encode())).map_err(|e| PccnError::io(&self.path, e))
    }
}

/// Bytes of the whole records at the start of `bytes` whose steps are at most `kept_step`.
fn kept_prefix(bytes: &[u8], kept_step: usize) -> usize {
    let mut kept = 0;
    for (data, end) in read_records(bytes).records {
        match Event::decode(&data) {
            Ok(event) if event.step >= 0 && event.step as usize <= kept_step => kept = end,
            Ok(_) | Err(_) => break,
        }
    }
    kept
}

fn now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(run_dir: &Path) -> Vec<i64> {
        let bytes = std::fs::read(run_dir.join(EVENT_FILE)).unwrap();
        let read = read_records(&bytes);
        assert_eq!(read.stopped, None);
        read.records.iter().map(|(d, _)| Event::decode(d).unwrap().step).collect()
    }

    #[test]
    fn a_resumed_log_drops_the_steps_after_its_checkpoint_and_a_torn_tail() {
        let dir = std::env::temp_dir().join(format!("pccn-event-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut log = EventLog::open(&dir, 0).unwrap();
        for step in 1..=5 {
            log.scalars(step, &[("train/loss".into(), step as f64)]).unwrap();
        }
        drop(log);
        // A killed writer's half record.
        let mut file = OpenOptions::new().append(true).open(dir.join(EVENT_FILE)).unwrap();
        file.write_all(&encode_record(b"half a record")[..9]).unwrap();
        drop(file);

        let mut log = EventLog::open(&dir, 3).unwrap();
        log.scalars(4, &[("train/loss".into(), 40.0)]).unwrap();
        drop(log);
        assert_eq!(steps(&dir), vec![0, 1, 2, 3, 4], "the version line, then each step once");
        let bytes = std::fs::read(dir.join(EVENT_FILE)).unwrap();
        let last = read_records(&bytes).records.pop().unwrap().0;
        assert_eq!(Event::decode(&last).unwrap().scalars, vec![("train/loss".to_string(), 40.0)]);

        // A fresh run keeps only the version line.
        EventLog::open(&dir, 0).unwrap();
        assert_eq!(steps(&dir), vec![0]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
