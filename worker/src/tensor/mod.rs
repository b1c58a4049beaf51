//! Tensor tools shared by the predictor (Section IV) and the navigator (Section V), which
//! know nothing of either: the training device, seeded initialisation, fused ops, host
//! kernels, gradient norms, and the one checkpoint codec.

pub mod checkpoint;
pub mod device;
pub mod fused;
pub mod grads;
pub mod init;
pub mod kernels;

use burn::tensor::Tensor;

/// A tensor's values on the host, row-major, as f32 (converted where stored otherwise).
pub fn to_host<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor.into_data().convert::<f32>().try_into_vec::<f32>().expect("data converted to f32 reads back as f32")
}
