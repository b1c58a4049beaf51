//! Gradients as a whole: the squared L2 norm of a module's gradients, and clipping by
//! the global norm (torch's `clip_grad_norm_`, which PPO's update uses, Section V).

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// The sum of the squared entries of every gradient in `grads` of a parameter of
/// `module` (a part of a model measures how much of the update reaches it).
pub fn squared_norm<M: Module>(module: &M, grads: &GradientsParams) -> f64 {
    let mut squares = SquaredNorm { grads, total: 0.0 };
    module.visit(&mut squares);
    squares.total
}

/// Scales every gradient of `module` in `grads` by `min(1, max_norm / (norm + 1e-6))`,
/// `norm` the L2 norm over all of them together (torch's `clip_grad_norm_`); returns `norm`.
pub fn clip_global_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    let norm = squared_norm(module, grads).sqrt();
    let scale = max_norm / (norm + 1e-6);
    if scale < 1.0 {
        module.visit(&mut ScaleGradients { grads, scale });
    }
    norm
}

/// Sums the squared entries of every parameter's gradient.
struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    total: f64,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(grad) = self.grads.get::<D>(param.id) {
            self.total += f64::from((grad.clone() * grad).sum().into_scalar::<f32>());
        }
    }
}

/// Multiplies every parameter's gradient by `scale`.
struct ScaleGradients<'a> {
    grads: &'a mut GradientsParams,
    scale: f64,
}

impl ModuleVisitor for ScaleGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(grad) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, grad.mul_scalar(self.scale));
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::{Device, Distribution};

    use super::*;
    use crate::tensor::device::training_device;

    /// Two layers in a row: a module with more than one parameter tensor of each rank.
    #[derive(Module, Debug)]
    struct TwoLayers {
        first: Linear,
        second: Linear,
    }

    impl TwoLayers {
        fn new(device: &Device) -> Self {
            Self { first: LinearConfig::new(128, 64).init(device), second: LinearConfig::new(64, 2).init(device) }
        }

        fn forward(&self, x: Tensor<2>) -> Tensor<2> {
            self.second.forward(self.first.forward(x))
        }
    }

    fn total_norm(net: &TwoLayers, grads: &mut GradientsParams) -> f64 {
        squared_norm(net, grads).sqrt()
    }

    #[test]
    fn clipping_scales_all_gradients_by_one_global_factor() {
        let device = training_device();
        let net = TwoLayers::new(&device);
        let x = Tensor::<2>::random([3, 128], Distribution::Uniform(-1.0, 1.0), &device);
        let loss = net.forward(x).powi_scalar(2).sum().mul_scalar(10.0);
        let mut grads = GradientsParams::from_grads(loss.backward(), &net);
        let before = total_norm(&net, &mut grads);
        assert!(1.0 < before, "{before}");
        let weight_before: Vec<f32> =
            grads.get::<2>(net.second.weight.id).expect("grad").into_data().try_to_vec().expect("f32");
        let returned = clip_global_norm(&net, &mut grads, 0.5);
        assert!((returned - before).abs() < 1e-9, "the norm before clipping is returned");
        let after = total_norm(&net, &mut grads);
        assert!((after - 0.5).abs() < 1e-4, "{after}");
        let weight_after: Vec<f32> =
            grads.get::<2>(net.second.weight.id).expect("grad").into_data().try_to_vec().expect("f32");
        let factor = 0.5 / before;
        for (a, b) in weight_after.iter().zip(&weight_before) {
            assert!((f64::from(*a) - factor * f64::from(*b)).abs() < 1e-6, "one factor for every parameter");
        }
        // Below the limit nothing changes.
        assert!((clip_global_norm(&net, &mut grads, 1.0) - 0.5).abs() < 1e-4);
        assert!((total_norm(&net, &mut grads) - 0.5).abs() < 1e-4);
    }
}
