//! Tensor tools shared by the predictor and the navigator, which know nothing of
//! either: gradient norms and clipping.

pub mod grads;
