//! Neighbour lists moved onto a device, in the form the layer consumes.

use burn::tensor::{Device, Int, Tensor, TensorData};
use rayon::prelude::*;

use crate::geometry::Neighborhood;

/// A [`Neighborhood`] as tensors on one device.
///
/// Built once per point set and shared by every layer that convolves over it.
#[derive(Clone, Debug)]
pub struct NeighborTensors {
    /// Global support indices, `[m, k]`.
    pub indices: Tensor<2, Int>,
    /// 1.0 for a real neighbour, 0.0 for a padding slot, `[m, k]`; `None` when every slot is
    /// real (plain KNN over clouds of at least k points), which saves a multiply per layer.
    pub mask: Option<Tensor<2>>,
    /// `1 / |S(y_i)|` per output point (1 where a point has no neighbour), `[m, 1]`.
    pub inverse_count: Tensor<2>,
}

impl NeighborTensors {
    /// Uploads `neighborhood` to `device`.
    pub fn new(neighborhood: &Neighborhood, device: &Device) -> Self {
        // Converted in parallel: a lidar frame has millions of slots. As i32, the default int
        // type of flex and wgpu, so that those upload the table without another conversion.
        let indices: Vec<i32> = neighborhood.indices.par_iter().map(|&i| i32::try_from(i).expect("support index beyond i32")).collect();
        Self::upload(indices, &neighborhood.valid, [neighborhood.queries, neighborhood.k], device)
    }

    /// Uploads `neighborhood` to `device`, its index buffer reused as the `i32` table: no second
    /// `[m, k]` buffer on the host (25 MB for a lidar frame at k = 50).
    pub fn from_owned(mut neighborhood: Neighborhood, device: &Device) -> Self {
        let indices = into_i32(std::mem::take(&mut neighborhood.indices));
        Self::upload(indices, &neighborhood.valid, [neighborhood.queries, neighborhood.k], device)
    }

    /// The tensors of an `[m, k]` table: `indices` (as i32) and which slots are `valid`.
    fn upload(indices: Vec<i32>, valid: &[bool], [m, k]: [usize; 2], device: &Device) -> Self {
        let indices = Tensor::<2, Int>::from_data(TensorData::new(indices, [m, k]), device);
        let inverse_count: Vec<f32> =
            (0..m).into_par_iter().map(|i| 1.0 / valid[i * k..(i + 1) * k].iter().filter(|v| **v).count().max(1) as f32).collect();
        let inverse_count = Tensor::<2>::from_data(TensorData::new(inverse_count, [m, 1]), device);
        let mask = (!valid.par_iter().all(|v| *v)).then(|| {
            let mask: Vec<f32> = valid.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
            Tensor::<2>::from_data(TensorData::new(mask, [m, k]), device)
        });
        NeighborTensors { indices, mask, inverse_count }
    }

    /// The same table with a mask even where every slot is real (all ones), so that the fused
    /// kernel gets one weight per slot instead of one per row: for checking both paths.
    pub fn with_slot_mask(mut self) -> Self {
        if self.mask.is_none() {
            self.mask = Some(Tensor::ones(self.indices.dims(), &self.indices.device()));
        }
        self
    }

    /// `[m, k]`.
    pub fn dims(&self) -> [usize; 2] {
        self.indices.dims()
    }

    /// The same neighbours on another device.
    pub fn to_device(&self, device: &Device) -> Self {
        NeighborTensors {
            indices: self.indices.clone().to_device(device),
            mask: self.mask.clone().map(|m| m.to_device(device)),
            inverse_count: self.inverse_count.clone().to_device(device),
        }
    }

    /// Gathers the rows of `values` `[n, c]` at every neighbour slot: `[m * k, c]`.
    ///
    /// Uses `gather` rather than `select`: `select`'s backward (`select_assign` with add) sums
    /// wrongly on wgpu once there are 2^16 or more indices, while `gather`'s backward is right.
    pub fn gather_rows(&self, values: Tensor<2>) -> Tensor<2> {
        let [m, k] = self.dims();
        let [_, c] = values.dims();
        let index = self.indices.clone().reshape([m * k, 1]).expand([m * k, c]);
        values.gather(0, index)
    }
}

/// The same values as `i32`, in the same allocation.
///
/// # Panics
/// When an index does not fit in `i32`.
fn into_i32(indices: Vec<u32>) -> Vec<i32> {
    assert!(indices.par_iter().all(|&i| i <= i32::MAX as u32), "support index beyond i32");
    let mut indices = std::mem::ManuallyDrop::new(indices);
    // SAFETY: the buffer is the vector's own (not dropped, by ManuallyDrop); u32 and i32 have the
    // same size and alignment, and every value checked above means the same as an i32.
    unsafe { Vec::from_raw_parts(indices.as_mut_ptr() as *mut i32, indices.len(), indices.capacity()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_owned_neighbourhood_uploads_the_same_tensors() {
        let device = Device::flex();
        let neighborhood =
            Neighborhood { indices: vec![2, 0, 1, 1, 0, 2], valid: vec![true, true, false, true, true, true], queries: 3, k: 2 };
        let (borrowed, owned) = (NeighborTensors::new(&neighborhood, &device), NeighborTensors::from_owned(neighborhood, &device));
        let ints = |t: &Tensor<2, Int>| t.clone().into_data().convert::<i64>().try_to_vec::<i64>().unwrap();
        let floats = |t: &Tensor<2>| t.clone().into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        assert_eq!(ints(&owned.indices), [2, 0, 1, 1, 0, 2]);
        assert_eq!(ints(&owned.indices), ints(&borrowed.indices));
        assert_eq!(floats(&owned.inverse_count), [0.5, 1.0, 0.5]);
        assert_eq!(floats(owned.mask.as_ref().unwrap()), floats(borrowed.mask.as_ref().unwrap()));
    }

    #[test]
    #[should_panic(expected = "beyond i32")]
    fn an_index_beyond_i32_is_refused() {
        into_i32(vec![0, 1 << 31]);
    }
}
