//! Host views of flex tensors for the fused ops, and tensors from host buffers.
//! No part of the paper: plumbing under `fused/`.

use std::borrow::Cow;

use burn::backend::flex::FlexTensor;
use burn::tensor::TensorData;

/// A tensor's f32 values, row-major and contiguous (copied only when they are not).
///
/// # Panics
/// If the tensor is not f32 (the predictor's tensors all are).
pub fn values(tensor: &FlexTensor) -> Cow<'_, [f32]> {
    match tensor.as_slice::<f32>() {
        Some(values) => Cow::Borrowed(values),
        None => Cow::Owned(tensor.to_contiguous().as_slice::<f32>().expect("the predictor's tensors are f32").to_vec()),
    }
}

/// A `[rows, columns]` tensor owning `values` (no copy).
pub fn tensor(values: Vec<f32>, shape: [usize; 2]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}
