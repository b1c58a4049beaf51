//! Fused CPU kernels for inference: GRU-CG / GRU-HG (Section IV-D) and the decoder's per-type edge functions (eq. agg).
//! Used where no gradient is needed on burn-flex (evaluation, serving); training keeps burn's differentiable ops.
//!
//! These kernels copy a module's weights to the host once per rollout and compute with
//! the shared host kernels ([`crate::tensor::kernels`]). Each is tested against the burn
//! modules it replaces.

/// The encoder's deterministic part (eq. graph_attention and the second edge round).
pub mod encoder;
/// The stacked GRU.
pub mod gru;
/// The MLPs.
pub mod mlp;
/// The split pair MLP on chosen pairs.
pub mod pairs;

use crate::tensor::kernels::NotF32;

pub use encoder::HostEncoder;
pub use gru::{HostGru, HostGruState};
pub use pairs::HostPairMlp;

/// Why a module cannot run on the host kernels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HostError {
    /// The kernel implements burn's `reset_after = true` form only.
    #[error("GRU layer {0}: only reset_after = true (PyTorch's form) has a host kernel")]
    ResetBefore(usize),
    /// A parameter's values could not be read as f32.
    #[error(transparent)]
    Dtype(#[from] NotF32),
}
