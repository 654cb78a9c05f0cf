//! A network as one safetensors file, with the checkpoint's training state in its metadata, so
//! that pccn reads the file back as a checkpoint (weights, no optimizer state).

use std::io::Read;
use std::path::Path;

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};

use super::load_error::shortened;
use super::training_state::TrainingState;
use crate::error::{PccnError, Result};
use crate::io::write_atomically;

/// Metadata key of the training state (`state.json`'s JSON).
pub const STATE_KEY: &str = "pccn.training_state";
/// Metadata key of the experiment (RON).
pub const EXPERIMENT_KEY: &str = "pccn.experiment";
/// The longest safetensors header read (the tensor table and the metadata), in bytes.
const MAX_HEADER: u64 = 100 << 20;

/// Whether `path` names a safetensors file (by its extension).
pub fn is_safetensors(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("safetensors"))
}

/// Writes `model` with `state` as metadata to `path` (atomically).
///
/// # Errors
/// The model cannot be serialised, or the file cannot be written (naming it).
pub fn write_safetensors<M: Module>(model: &M, state: &TrainingState, path: &Path) -> Result<()> {
    let state_json = serde_json::to_string(state).expect("the training state serialises");
    let mut store = SafetensorsStore::from_bytes(None).metadata(STATE_KEY, state_json).metadata(EXPERIMENT_KEY, state.experiment.clone());
    model.save_into(&mut store).map_err(|e| PccnError::format(path, format!("cannot serialise the network: {e}")))?;
    let bytes = store.get_bytes().map_err(|e| PccnError::format(path, format!("cannot serialise the network: {e}")))?;
    write_atomically(path, &bytes)
}

/// The training state saved in a file [`write_safetensors`] wrote; only the header is read.
///
/// # Errors
/// An unreadable file, a header that is not safetensors' (its declared length larger than the
/// file or than 100 MiB, not JSON), or one without pccn's metadata; each names the file.
pub fn read_safetensors_state(path: &Path) -> Result<TrainingState> {
    let header = read_header(path)?;
    let state = header.get("__metadata__").and_then(|m| m.get(STATE_KEY)).and_then(|s| s.as_str()).ok_or_else(|| {
        PccnError::format(
            path,
            format!("a safetensors file without pccn's training state (metadata `{STATE_KEY}`): was it written by pccn-export?"),
        )
    })?;
    serde_json::from_str(state).map_err(|e| PccnError::format(path, format!("metadata `{STATE_KEY}`: {e}")))
}

/// The JSON header of the safetensors file `path` (the tensor table and the metadata); only the
/// header is read, and never more bytes than the file holds.
fn read_header(path: &Path) -> Result<serde_json::Value> {
    let bad = |message: String| PccnError::format(path, message);
    let mut file = std::fs::File::open(path).map_err(|e| PccnError::io(path, e))?;
    let size = file.metadata().map_err(|e| PccnError::io(path, e))?.len();
    let mut length = [0u8; 8];
    file.read_exact(&mut length)
        .map_err(|_| bad(format!("not a safetensors file: {size} bytes, shorter than its 8-byte header length")))?;
    let length = u64::from_le_bytes(length);
    if length > size - 8 || length > MAX_HEADER {
        return Err(bad(format!("not a safetensors file: its header claims {length} bytes, the file holds {}", size - 8)));
    }
    let mut header = vec![0u8; length as usize];
    file.read_exact(&mut header).map_err(|e| PccnError::io(path, e))?;
    serde_json::from_slice(&header).map_err(|e| bad(format!("not a safetensors file: its header is not JSON ({e})")))
}

/// Loads the weights of a file [`write_safetensors`] wrote into `model` (built from the same
/// experiment).
///
/// # Errors
/// The file does not hold the network's tensors with their shapes (naming the file).
pub fn load_safetensors<M: Module>(path: &Path, mut model: M) -> Result<M> {
    let mut store = SafetensorsStore::from_file(path);
    model.load_from(&mut store).map_err(|e| PccnError::format(path, format!("cannot load the weights: {}", shortened(&e.to_string()))))?;
    Ok(model)
}

/// The name and shape of every tensor of a safetensors file, sorted by name.
///
/// # Errors
/// As [`read_safetensors_state`] for the header.
pub fn tensor_table(path: &Path) -> Result<Vec<(String, Vec<usize>)>> {
    let tensors = read_header(path)?;
    let mut table: Vec<(String, Vec<usize>)> = tensors
        .as_object()
        .into_iter()
        .flatten()
        .filter(|(name, _)| *name != "__metadata__")
        .map(|(name, info)| {
            let shape =
                info.get("shape").and_then(|s| s.as_array()).map(|s| s.iter().filter_map(|d| d.as_u64()).map(|d| d as usize).collect());
            (name.clone(), shape.unwrap_or_default())
        })
        .collect();
    table.sort();
    Ok(table)
}
