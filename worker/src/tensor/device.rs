//! The device the predictor (Section IV) and the navigator (Section V) train on.
//! One place, so that moving training to another backend is a one-line change.

use burn::tensor::Device;

/// The training device: burn-flex on the CPU with autodiff. Another backend's
/// device (`Device::cuda(..).autodiff()`) runs the same code.
pub fn training_device() -> Device {
    Device::flex().autodiff()
}
