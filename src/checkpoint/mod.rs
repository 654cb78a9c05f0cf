//! Checkpoints: model, optimizer state, epoch, step, data-order seed, the experiment as run and
//! the metrics so far, written atomically (a temporary folder, then one rename), the last few
//! and the best kept.
//!
//! Layout of a run folder:
//!
//! ```text
//! experiment.ron            the experiment as run, overrides included
//! metrics.jsonl             one line per finished epoch
//! best.json                 which checkpoint is best, and by what
//! checkpoints/epoch-0003/   model.bpk, optimizer.bpk, state.json
//! ```

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Bytes;

mod load_error;
mod safetensors_file;
mod training_state;

pub(crate) use load_error::shortened;
pub use safetensors_file::{
    EXPERIMENT_KEY, STATE_KEY, is_safetensors, load_safetensors, read_safetensors_state, tensor_table, write_safetensors,
};
pub use training_state::{BestRecord, EpochRecord, TrainingState};

use crate::error::{PccnError, Result};
use crate::io::write_atomically;

const MODEL_FILE: &str = "model.bpk";
const OPTIMIZER_FILE: &str = "optimizer.bpk";
const STATE_FILE: &str = "state.json";
const BEST_FILE: &str = "best.json";

/// The checkpoint folder's `sha256sum`-format list of its files (`sha256sum -c SHA256SUMS`
/// checks a checkpoint by hand); it covers `state.json`, which cannot record its own.
const SUMS_FILE: &str = "SHA256SUMS";

/// SHA-256 of `bytes`, as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// `Ok` when `bytes` (the file `path`) has the recorded checksum, else an error naming the file.
fn verify(path: &Path, bytes: &[u8], recorded: Option<&str>) -> Result<()> {
    match recorded {
        Some(expected) if sha256_hex(bytes) != expected => {
            Err(PccnError::format(path, format!("damaged: its SHA-256 is not the {expected} recorded when the checkpoint was written")))
        }
        _ => Ok(()),
    }
}

/// The checksum `SHA256SUMS` of `dir` records for `file`, if the list exists and names it.
fn listed_checksum(dir: &Path, file: &str) -> Result<Option<String>> {
    let path = dir.join(SUMS_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let bytes = std::fs::read(&path).map_err(|e| PccnError::io(&path, e))?;
    let text = String::from_utf8_lossy(&bytes);
    Ok(text.lines().find_map(|line| {
        let (sum, name) = line.split_once("  ")?;
        (name == file).then(|| sum.to_string())
    }))
}

/// The seed of epoch `epoch`'s data order.
pub fn data_order_seed(seed: u64, epoch: usize) -> u64 {
    seed ^ (epoch as u64 + 1).wrapping_mul(0xA24B_AED4_963E_E407)
}

/// One checkpoint on disk.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// Its folder (for an export, the folder holding the file).
    pub dir: PathBuf,
    /// Its `state.json`.
    pub state: TrainingState,
    /// A safetensors file written by `pccn-export` (weights and state, no optimizer state), when
    /// the checkpoint is one ([`write_safetensors`]).
    pub export: Option<PathBuf>,
}

impl Checkpoint {
    /// Opens a checkpoint folder, a file inside one (`model.bpk`, `state.json`), or a run folder
    /// (its best checkpoint, else its latest).
    pub fn open(path: &Path) -> Result<Self> {
        if path.is_file() && is_safetensors(path) {
            let state = read_safetensors_state(path)?;
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            return Ok(Checkpoint { dir, state, export: Some(path.to_path_buf()) });
        }
        let dir = if path.is_file() {
            path.parent().map(Path::to_path_buf).unwrap_or_default()
        } else if path.join(STATE_FILE).is_file() {
            path.to_path_buf()
        } else if path.join("checkpoints").is_dir() {
            let store = CheckpointStore::new(path);
            match store.best()? {
                Some(best) => best,
                None => store.latest()?.ok_or_else(|| PccnError::format(path, "this run folder holds no checkpoint yet"))?,
            }
        } else {
            return Err(PccnError::format(
                path,
                "not a checkpoint: expected a run folder (with checkpoints/), a checkpoint folder (with state.json) or a file inside one",
            ));
        };
        let state_path = dir.join(STATE_FILE);
        // From bytes: serde_json names the line of a byte that is not UTF-8 too.
        let bytes = std::fs::read(&state_path).map_err(|e| PccnError::io(&state_path, e))?;
        verify(&state_path, &bytes, listed_checksum(&dir, STATE_FILE)?.as_deref())?;
        let state = serde_json::from_slice(&bytes).map_err(|e| PccnError::format(&state_path, e.to_string()))?;
        Ok(Checkpoint { dir, state, export: None })
    }

    /// The checkpoint folder, or the export file.
    pub fn location(&self) -> &Path {
        self.export.as_deref().unwrap_or(&self.dir)
    }

    /// Where the training state was read from: `state.json`, or the export file.
    pub fn state_path(&self) -> PathBuf {
        self.export.clone().unwrap_or_else(|| self.dir.join(STATE_FILE))
    }

    /// An error for an export where a checkpoint folder is needed.
    fn verify_is_folder(&self) -> Result<()> {
        match &self.export {
            Some(file) => {
                Err(PccnError::format(file, "an export holds the weights without the optimizer state: resume from the run folder"))
            }
            None => Ok(()),
        }
    }

    /// The bytes of the checkpoint file `name`, checked against the checksum recorded for it.
    fn verified_file(&self, name: &str) -> Result<Vec<u8>> {
        let path = self.dir.join(name);
        let bytes = std::fs::read(&path).map_err(|e| PccnError::io(&path, e))?;
        verify(&path, &bytes, self.state.checksums.get(name).map(String::as_str))?;
        Ok(bytes)
    }

    /// Checks every file of the checkpoint against its recorded checksum (`state.json` was
    /// checked when it was opened).
    ///
    /// # Errors
    /// The first missing or damaged file, named.
    pub fn verify(&self) -> Result<()> {
        self.verify_is_folder()?;
        for name in [MODEL_FILE, OPTIMIZER_FILE] {
            self.verified_file(name)?;
        }
        Ok(())
    }

    /// Loads the weights into `model` (built from the same config).
    pub fn load_model<M: Module>(&self, mut model: M) -> Result<M> {
        if let Some(file) = &self.export {
            return load_safetensors(file, model);
        }
        let path = self.dir.join(MODEL_FILE);
        let bytes = self.verified_file(MODEL_FILE)?;
        let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(bytes)));
        model
            .load_from(&mut store)
            .map_err(|e| PccnError::format(&path, format!("cannot load the weights: {}", shortened(&e.to_string()))))?;
        Ok(model)
    }

    /// Loads the optimizer state.
    pub fn load_optimizer(&self, optimizer: ModuleOptimizer) -> Result<ModuleOptimizer> {
        self.verify_is_folder()?;
        let path = self.dir.join(OPTIMIZER_FILE);
        let bytes = self.verified_file(OPTIMIZER_FILE)?;
        let bad = |e: &dyn std::fmt::Display| PccnError::format(&path, format!("cannot load the optimizer state: {e}"));
        // burn-optim panics on a state tensor without a parameter id (a damaged file): look first.
        let tensors = burn::store::burn_pack::Reader::from_bytes(Bytes::from_bytes_vec(bytes.clone()))
            .and_then(|reader| reader.into_tensors())
            .map_err(|e| bad(&e))?;
        for tensor in tensors {
            let (name, _, _, param_id, _) = tensor.into_parts().map_err(|e| bad(&e))?;
            if param_id.is_none() {
                return Err(bad(&format!("tensor `{name}` carries no parameter id")));
            }
        }
        optimizer.from_bytes(Bytes::from_bytes_vec(bytes)).map_err(|e| bad(&e))
    }
}

/// The checkpoints of one run folder.
#[derive(Clone, Debug)]
pub struct CheckpointStore {
    run_dir: PathBuf,
}

impl CheckpointStore {
    /// The store of `run_dir`.
    pub fn new(run_dir: &Path) -> Self {
        CheckpointStore { run_dir: run_dir.to_path_buf() }
    }

    fn checkpoints_dir(&self) -> PathBuf {
        self.run_dir.join("checkpoints")
    }

    /// Writes a checkpoint for `state.epoch` (`epoch-NNNN`, or `epoch-NNNN-batch-NNNNNN` inside
    /// an epoch), points `best.json` at it when it is the best, and removes all but the last
    /// `keep_last` (and the best).
    pub fn save<M: Module>(&self, model: &M, optimizer: &ModuleOptimizer, state: &TrainingState, keep_last: usize) -> Result<PathBuf> {
        let root = self.checkpoints_dir();
        std::fs::create_dir_all(&root).map_err(|e| PccnError::io(&root, e))?;
        let name = match state.batches_done {
            0 => format!("epoch-{:04}", state.epoch),
            b => format!("epoch-{:04}-batch-{b:06}", state.epoch),
        };
        let final_dir = root.join(&name);
        let tmp = root.join(format!(".tmp-{name}-{}", std::process::id()));
        let io = |p: &Path, e| PccnError::io(p, e);
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
        }
        std::fs::create_dir(&tmp).map_err(|e| io(&tmp, e))?;
        // A failed write (a full disk, a permission) leaves the earlier checkpoints as they
        // were and no partial folder behind; the error names the file and the checkpoint.
        // burn's RunningState (batch norm's running mean and variance) keeps its latest update
        // aside until something syncs it, and a record read before that holds the statistics of
        // one step earlier (a resume inside an epoch then drifted). `valid` syncs it in place,
        // without changing what the next training step computes.
        let model = model.valid();
        let state = write_checkpoint_files(&tmp, &model, optimizer, state).map_err(|e| {
            let _ = std::fs::remove_dir_all(&tmp);
            PccnError::format(&final_dir, format!("could not write this checkpoint, earlier ones are untouched: {e}"))
        })?;

        // Re-training an epoch that already has a checkpoint (resuming from an older one):
        // move the old one aside first, so that a whole checkpoint exists at every moment.
        let old = root.join(format!(".tmp-old-{name}-{}", std::process::id()));
        if final_dir.exists() {
            std::fs::rename(&final_dir, &old).map_err(|e| io(&final_dir, e))?;
        }
        std::fs::rename(&tmp, &final_dir).map_err(|e| io(&final_dir, e))?;
        sync_dir(&root);
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(|e| io(&old, e))?;
        }

        if let Some(best) = &state.best {
            let text = serde_json::to_string_pretty(best).expect("best serialises");
            write_atomically(&self.run_dir.join(BEST_FILE), text.as_bytes())?;
        }
        self.prune(keep_last, state.best.as_ref().map(|b| b.checkpoint.as_str()))?;
        Ok(final_dir)
    }

    /// Finished checkpoints, oldest first, as `(epochs completed, folder)`; half-written ones
    /// are skipped. A checkpoint inside an epoch sorts after that epoch's start.
    pub fn list(&self) -> Result<Vec<(usize, PathBuf)>> {
        let root = self.checkpoints_dir();
        if !root.is_dir() {
            return Ok(vec![]);
        }
        let mut found = Vec::new();
        for entry in std::fs::read_dir(&root).map_err(|e| PccnError::io(&root, e))? {
            let path = entry.map_err(|e| PccnError::io(&root, e))?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            let (epoch, batch) = match name.strip_prefix("epoch-").map(|rest| rest.split_once("-batch-").unwrap_or((rest, "0"))) {
                Some((e, b)) => (e.parse::<usize>().ok(), b.parse::<usize>().ok()),
                None => (None, None),
            };
            if let (Some(epoch), Some(batch)) = (epoch, batch)
                && path.join(STATE_FILE).is_file()
            {
                found.push((epoch, batch, path));
            }
        }
        found.sort();
        let found: Vec<(usize, PathBuf)> = found.into_iter().map(|(e, _, p)| (e, p)).collect();
        Ok(found)
    }

    /// The newest finished checkpoint.
    pub fn latest(&self) -> Result<Option<PathBuf>> {
        Ok(self.list()?.pop().map(|(_, p)| p))
    }

    /// The checkpoint `best.json` names, if it still exists.
    pub fn best(&self) -> Result<Option<PathBuf>> {
        let path = self.run_dir.join(BEST_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let bytes = std::fs::read(&path).map_err(|e| PccnError::io(&path, e))?;
        let best: BestRecord = serde_json::from_slice(&bytes).map_err(|e| PccnError::format(&path, e.to_string()))?;
        let dir = self.checkpoints_dir().join(best.checkpoint);
        Ok(dir.join(STATE_FILE).is_file().then_some(dir))
    }

    fn prune(&self, keep_last: usize, best: Option<&str>) -> Result<()> {
        let all = self.list()?;
        let cut = all.len().saturating_sub(keep_last.max(1));
        for (_, dir) in &all[..cut] {
            if dir.file_name().and_then(|n| n.to_str()) != best {
                std::fs::remove_dir_all(dir).map_err(|e| PccnError::io(dir, e))?;
            }
        }
        // Leftovers of a process killed while writing.
        let root = self.checkpoints_dir();
        for entry in std::fs::read_dir(&root).map_err(|e| PccnError::io(&root, e))?.flatten() {
            let name = entry.file_name();
            if name.to_string_lossy().starts_with(".tmp-") && !name.to_string_lossy().ends_with(&format!("-{}", std::process::id())) {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
        Ok(())
    }
}

/// Writes the checkpoint's files into `dir`; the state written (with its checksums).
fn write_checkpoint_files<M: Module>(dir: &Path, model: &M, optimizer: &ModuleOptimizer, state: &TrainingState) -> Result<TrainingState> {
    let mut store = BurnpackStore::from_bytes(None);
    model.save_into(&mut store).map_err(|e| PccnError::format(dir, format!("cannot serialise the model: {e}")))?;
    let model_bytes = store.get_bytes().map_err(|e| PccnError::format(dir, format!("cannot serialise the model: {e}")))?;
    write_synced(&dir.join(MODEL_FILE), &model_bytes)?;
    let optim_bytes = optimizer.into_bytes().map_err(|e| PccnError::format(dir, format!("cannot serialise the optimizer: {e}")))?;
    write_synced(&dir.join(OPTIMIZER_FILE), &optim_bytes)?;
    let mut state = state.clone();
    state.checksums = [(MODEL_FILE, &model_bytes[..]), (OPTIMIZER_FILE, &optim_bytes[..])]
        .into_iter()
        .map(|(n, b)| (n.to_string(), sha256_hex(b)))
        .collect();
    let state_bytes = serde_json::to_string_pretty(&state).expect("state serialises").into_bytes();
    write_synced(&dir.join(STATE_FILE), &state_bytes)?;
    let sums: String = [(MODEL_FILE, &model_bytes[..]), (OPTIMIZER_FILE, &optim_bytes[..]), (STATE_FILE, &state_bytes[..])]
        .into_iter()
        .map(|(name, bytes)| format!("{}  {name}\n", sha256_hex(bytes)))
        .collect();
    write_synced(&dir.join(SUMS_FILE), sums.as_bytes())?;
    Ok(state)
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut file = std::fs::File::create(path).map_err(|e| PccnError::io(path, e))?;
    file.write_all(bytes).and_then(|_| file.sync_all()).map_err(|e| PccnError::io(path, e))
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}
