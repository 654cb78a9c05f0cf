//! pccn: deep parametric continuous convolutional networks (Wang, Suo, Ma, Pokrovsky and
//! Urtasun, CVPR 2018) on burn.
//!
//! Data flows one way: point sets ([`geometry`]) give neighbour lists, which the layers of
//! [`nn`] convolve over on any burn device ([`device`]).

pub mod device;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod config;
pub mod data;
pub mod io;
pub mod metrics;
pub mod models;
pub mod nn;
pub mod rng;
pub mod train;
pub mod bench;

pub use device::DeviceChoice;
pub use error::{PccnError, Result};
