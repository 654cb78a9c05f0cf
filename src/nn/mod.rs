//! Neural-network building blocks: the parametric continuous convolution and what deep
//! networks of it are made of.

mod continuous_conv;
mod flops;
mod fold_batch_norm;
pub mod fused;
mod global_pool;
mod kernel_mlp;
mod long_axis;
mod long_batch_norm;
mod max_pool3d;
mod neighbor_tensors;
mod point_sampler;
mod point_tiles;
mod residual_block;
mod resnet3d;

pub use continuous_conv::{ContinuousConv, ContinuousConvConfig, KernelForm};
pub use flops::{blocks_and_head_flops, conv_flops, fused_conv_flops, linear_flops, residual_block_flops};
pub use fold_batch_norm::{batch_norm_affine, fold_batch_norm};
pub use fused::{FORCED_HOST_KERNELS, ForcedKernel, HostKernel, KernelTrace, force_host_kernel, kernel_trace, reset_kernel_trace};
pub use global_pool::{broadcast_to_points, concat_global_feature, global_max_pool};
pub use kernel_mlp::{KernelActivation, KernelMlp, KernelMlpConfig};
pub use long_axis::{SAFE_REDUCE_LEN, add_row_bias, linear_rows, max_over_rows, sum_all};
pub use long_batch_norm::batch_norm;
pub use max_pool3d::max_pool3d;
pub use neighbor_tensors::NeighborTensors;
pub use point_sampler::PointSampler;
pub use point_tiles::{PointTile, PointTiles};
pub use residual_block::{ResidualBlock, ResidualBlockConfig};
pub use resnet3d::{ResBlock3d, ResNet3d, ResNet3dConfig, fold_batch_norm_conv3d};
