//! pccn: deep parametric continuous convolutional networks (Wang, Suo, Ma, Pokrovsky and
//! Urtasun, CVPR 2018) on burn.
//!
//! Data flows one way: point sets ([`geometry`]) give neighbour lists, which the layers of
//! [`nn`] convolve over on any burn device ([`DeviceChoice`]); [`data`] reads the datasets into
//! batches, [`models`] are built from the layers, an [`experiment`] file names a dataset and a
//! model (in the vocabulary of [`config`]), [`train`] fits them, [`eval`] scores them and
//! [`predict`] runs them on a user's files.
//!
//! ```
//! use pccn::DeviceChoice;
//! use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
//! use pccn::nn::{ContinuousConvConfig, NeighborTensors};
//! use burn::tensor::{Tensor, TensorData};
//!
//! // Four points on a line, each convolved over its 2 nearest neighbours.
//! let xyz = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 3.0, 0.0, 0.0];
//! let cloud = CloudBatch::single(xyz.clone(), 3);
//! let found = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: 2 }).unwrap();
//! assert_eq!(found.row(0).0, &[0, 1]);
//!
//! let device = DeviceChoice::FLEX.device();
//! let positions = Tensor::<2>::from_data(TensorData::new(xyz, [4, 3]), &device);
//! let features = Tensor::<2>::ones([4, 5], &device);
//! let layer = ContinuousConvConfig::new(5, 8).init(&device);
//! let h = layer.forward(features, positions.clone(), positions, &NeighborTensors::new(&found, &device));
//! assert_eq!(h.dims(), [4, 8]);
//! ```

#![warn(missing_docs)]

// The measurements behind the `pccn-bench` binary. Public only so that the binary and the
// integration tests that check the kernels against their dumps (tests/layer_dump.rs,
// tests/kernel_dumps.rs) can drive it; not part of the library's API, so hidden from its docs.
#[doc(hidden)]
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod data;
mod device;
mod error;
pub mod eval;
pub mod experiment;
pub mod export;
pub mod geometry;
pub mod io;
mod left_pack;
pub mod memory;
pub mod metrics;
pub mod models;
pub mod nn;
pub mod predict;
pub mod profile;
pub mod rng;
pub mod train;
pub mod viz;

pub use device::{BackendKind, DeviceChoice};
pub use error::{PccnError, Result};
