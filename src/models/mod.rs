//! The networks, one per file: a config and a module each, no loss, no optimizer.

mod indoor_pccn;

pub use indoor_pccn::{IndoorPccn, IndoorPccnConfig};

use burn::module::Module;

/// Parameter count and size in MB (f32 parameters, 10^6 bytes) of a module.
pub fn model_size<M: Module>(model: &M) -> (usize, f64) {
    let params = model.num_params();
    (params, params as f64 * 4.0 / 1e6)
}

use burn::tensor::Device;

use crate::config::ModelSpec;

/// Builds the network an experiment names, for `in_features` inputs and `classes` outputs.
pub fn build_segmentation_model(spec: &ModelSpec, in_features: usize, classes: usize, device: &Device) -> IndoorPccn {
    match spec {
        ModelSpec::IndoorPccn { layers, hidden, last, kernel_hidden, residual } => IndoorPccnConfig::new(in_features, classes)
            .with_layers(*layers)
            .with_hidden(*hidden)
            .with_last(*last)
            .with_kernel_hidden(kernel_hidden.clone())
            .with_residual(*residual)
            .init(device),
    }
}
