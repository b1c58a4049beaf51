//! The predictor's config sections: `model` (a paper preset plus overrides), `train` and `eval`.
//! It names the variants of the paper's Section IV and the ablations of Section VI-B (Tables I-V).
//!
//! A [`ModelSection`] is what a job config holds: a [`Preset`] named as in the
//! paper and any field left `None` to take the preset's or the dataset's value.
//! [`ModelSection::resolve`] turns it into a [`ModelConfig`], which has every
//! value set and is what the model, the checkpoint and the loss read. Dataset
//! defaults follow NOTES.md section 1 (types, M, prediction period, encoding
//! horizon per dataset).

use serde::{Deserialize, Serialize};

use crate::job::ConfigError;
use crate::predict::data::DatasetName;

/// How a relation branch (pairwise graph or hypergraph) is inferred.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Inference {
    /// The branch is absent: its relations send no messages in the decoder.
    None,
    /// Inferred once from the observed window (S in the paper's tables).
    Static,
    /// Re-inferred every prediction period over the sliding window and evolved by a
    /// GRU over the relation distributions (D in the paper's tables).
    Dynamic,
}

impl Inference {
    /// Whether the branch exists.
    pub fn is_on(self) -> bool {
        !matches!(self, Self::None)
    }
}

/// The attention weights of eq. graph_attention and eq. hypergraph_attention.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Attention {
    /// GAT-style learned weights in the graph and the hypergraph attention (the full model).
    Learned,
    /// Learned graph attention, equal hypergraph-attention weights (every member of a
    /// hyperedge weighs the same): the paper's equal-attention row, "our method without
    /// the hypergraph attention" (the `equal_attention` preset).
    EqualHypergraph,
    /// Equal weights in both: every neighbour and every member weighs the same.
    Equal,
}

impl Attention {
    /// Whether eq. graph_attention's alpha_ij are learned (else equal shares).
    pub fn graph_learned(self) -> bool {
        matches!(self, Self::Learned | Self::EqualHypergraph)
    }

    /// Whether eq. hypergraph_attention's alpha_mi are learned (else equal shares).
    pub fn hypergraph_learned(self) -> bool {
        self == Self::Learned
    }
}

/// How a variant whose branches are all static decodes the future.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StaticDecoding {
    /// Through the sliding window, T_p frames per step with the relations inferred at
    /// beta = 0 kept (default): the dynamic variants' decoder, so a static row differs
    /// from a dynamic one only by not re-inferring relations, as the paper's ablation reads.
    SlidingWindow,
    /// All the future frames in one step (revision 1 of `predict.train`).
    OneShot,
}

impl StaticDecoding {
    /// What a checkpoint written before the field existed did.
    fn of_old_checkpoints() -> Self {
        Self::OneShot
    }
}

/// How node-to-hyperedge membership is sampled from the MLP's logits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Membership {
    /// Each entry I_im is its own two-class Gumbel-softmax (in / out), so a node may
    /// join several hyperedges or none: the paper's "sampling I_HG,im (1 or 0)".
    Independent,
    /// Each node's row is one Gumbel-softmax over the M hyperedges (one group per node):
    /// ours, the default with L_IM, since the paper's form finds no groups.
    OneOf,
}

/// The paper's variants (Tables I and II), each a setting of the model fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Static conventional graph only.
    Scg,
    /// Static hypergraph only.
    Shg,
    /// Static graph and hypergraph.
    ScgShg,
    /// Dynamic graph and hypergraph, no regularizer.
    DcgDhg,
    /// Dynamic, with the smoothness loss.
    DcgDhgSm,
    /// Dynamic, with smoothness and sharpness.
    DcgDhgSmSh,
    /// The full model with equal attention weights.
    EqualAttention,
    /// DCG + DHG + SM + SH + SP with learned attention (the paper's model; like every
    /// variant with a group branch, with our one-hyperedge-per-node memberships and L_IM
    /// unless `membership` and `membership_information_weight` say otherwise).
    #[default]
    Full,
}

/// The `model` section: a preset plus optional overrides of any field of [`ModelConfig`].
/// A field left out takes the preset's value, or the dataset's where the paper
/// sets one per dataset (types, M, period, horizon).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// The variant: `scg`, `shg`, `scg_shg`, `dcg_dhg`, `dcg_dhg_sm`,
    /// `dcg_dhg_sm_sh`, `equal_attention` or `full` (default).
    #[serde(default)]
    pub preset: Preset,
    /// Pairwise branch: `none`, `static` or `dynamic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pairwise: Option<Inference>,
    /// Group (hypergraph) branch: `none`, `static` or `dynamic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<Inference>,
    /// `learned` or `equal` attention weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attention: Option<Attention>,
    /// Membership sampling: `one_of` (default where there is a group branch: ours) or
    /// `independent` (the paper's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub membership: Option<Membership>,
    /// Edge types L_CG, "no edge" included (synthetic, eth_ucy, nba: 3; sdd: 5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_types: Option<usize>,
    /// Hyperedge types L_HG, "no hyperedge" included (as `edge_types`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hyperedge_types: Option<usize>,
    /// Maximum hyperedges M (synthetic, eth_ucy, nba: 5; sdd: 8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_hyperedges: Option<usize>,
    /// Prediction period T_p in frames between re-inferences (synthetic: 1;
    /// eth_ucy, sdd: 4; nba: 5); static variants decode T_p frames per step too,
    /// unless `static_decoding` is `one_shot`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction_period: Option<usize>,
    /// How all-static variants decode: `sliding_window` (default) or `one_shot`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_decoding: Option<StaticDecoding>,
    /// Encoding horizon T_h: frames in the sliding window the encoder reads
    /// (synthetic: 4; eth_ucy, sdd: 8; nba: 5); at most the observed length.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding_horizon: Option<usize>,
    /// Width of every MLP layer (128).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hidden: Option<usize>,
    /// Width of the 2-layer relation-evolution GRUs (128).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gru_hidden: Option<usize>,
    /// Gumbel-softmax temperature tau (0.5, NRI / EvolveGraph lineage).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Constant variance sigma^2 of the Gaussian displacement output; L_Rec is its NLL,
    /// sum (x - mu)^2 / (2 sigma^2). 0.5 (default) makes it the paper's L_Rec =
    /// sum ||x - mu||^2 (Section IV-F), weighed against KL, SM, SH, SP as the paper
    /// weighs them; NRI's 5e-5 scales L_Rec by 10^4 and leaves the regularizers near no-ops.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_variance: Option<f64>,
    /// Weight of the KL to the uniform prior, alpha_KL for both branches (1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kl_weight: Option<f64>,
    /// Weight of the smoothness loss L_SM (0.001 where the preset has SM, else 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smoothness_weight: Option<f64>,
    /// Weight of the sharpness loss L_SH (0.001 where the preset has SH, else 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sharpness_weight: Option<f64>,
    /// Weight of the sparsity loss L_SP (0.001 where the preset has SP, else 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sparsity_weight: Option<f64>,
    /// Weight of L_IM, minus the mutual information of nodes and hyperedges (30 where
    /// there is a group branch: ours; 0 is the paper, which has no membership term; see
    /// [`ModelConfig::membership_information_weight`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub membership_information_weight: Option<f64>,
}

/// Every setting of the model, resolved. Stored in checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The preset this was resolved from (for reports only).
    pub preset: Preset,
    /// Pairwise branch.
    pub pairwise: Inference,
    /// Group branch.
    pub group: Inference,
    /// Attention weights.
    pub attention: Attention,
    /// Membership sampling.
    pub membership: Membership,
    /// L_CG, "no edge" included.
    pub edge_types: usize,
    /// L_HG, "no hyperedge" included.
    pub hyperedge_types: usize,
    /// M.
    pub max_hyperedges: usize,
    /// T_p.
    pub prediction_period: usize,
    /// How all-static variants decode.
    #[serde(default = "StaticDecoding::of_old_checkpoints")]
    pub static_decoding: StaticDecoding,
    /// T_h.
    pub encoding_horizon: usize,
    /// MLP width.
    pub hidden: usize,
    /// GRU width.
    pub gru_hidden: usize,
    /// tau.
    pub tau: f64,
    /// sigma^2.
    pub output_variance: f64,
    /// alpha_KL.
    pub kl_weight: f64,
    /// alpha_SM.
    pub smoothness_weight: f64,
    /// alpha_SH.
    pub sharpness_weight: f64,
    /// alpha_SP.
    pub sparsity_weight: f64,
    /// Weight of L_IM, minus the mutual information between a window's nodes and its
    /// hyperedges (loss.rs; not in the paper, which has no term on I_PIM). Without it
    /// the memberships stay near their initial 1/2, or, sharpened alone, put every
    /// node in the same hyperedges, and score ARI 0. Absent in
    /// checkpoints before it: 0.
    #[serde(default)]
    pub membership_information_weight: f64,
    /// Observed frames of the data the model was built for.
    pub obs_len: usize,
    /// Predicted frames of the data the model was built for.
    pub pred_len: usize,
}

impl ModelConfig {
    /// Whether relations are re-inferred every period (either branch dynamic).
    pub fn is_dynamic(&self) -> bool {
        matches!(self.pairwise, Inference::Dynamic) || matches!(self.group, Inference::Dynamic)
    }

    /// Frames decoded per step of the sliding window: T_p, or the whole future for an
    /// all-static variant decoded in one shot.
    pub fn period(&self) -> usize {
        match (self.is_dynamic(), self.static_decoding) {
            (false, StaticDecoding::OneShot) => self.pred_len,
            _ => self.prediction_period.min(self.pred_len),
        }
    }

    /// Relational steps needed to cover the future.
    #[cfg(test)]
    pub fn n_periods(&self) -> usize {
        self.pred_len.div_ceil(self.period())
    }

    /// The same model with the group branch off and the pairwise branch static:
    /// what the warm-up stage trains (Section IV "Training Strategy").
    #[must_use]
    pub fn warm_up(&self) -> Self {
        Self {
            pairwise: Inference::Static,
            group: Inference::None,
            smoothness_weight: 0.0,
            sharpness_weight: 0.0,
            sparsity_weight: 0.0,
            membership_information_weight: 0.0,
            ..self.clone()
        }
    }

    /// Whether this variant has a warm-up stage: anything beyond a static pairwise graph.
    pub fn has_warm_up(&self) -> bool {
        self.group.is_on() || self.is_dynamic() || !self.pairwise.is_on()
    }

    /// Checks the invariants the model relies on.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let field = |name: &str, message: &str| Err(ConfigError::field(name, message));
        if !self.pairwise.is_on() && !self.group.is_on() {
            return field("group", "at least one of pairwise and group must be on");
        }
        if self.edge_types < 2 {
            return field("edge_types", "must be at least 2 (\"no edge\" and one relation)");
        }
        if self.hyperedge_types < 2 {
            return field("hyperedge_types", "must be at least 2 (\"no hyperedge\" and one relation)");
        }
        if self.max_hyperedges < 1 {
            return field("max_hyperedges", "must be at least 1");
        }
        if self.prediction_period < 1 {
            return field("prediction_period", "must be at least 1");
        }
        if self.encoding_horizon < 2 || self.obs_len < self.encoding_horizon {
            return Err(ConfigError::field(
                "encoding_horizon",
                format!("must be at least 2 and at most the observed length {}", self.obs_len),
            ));
        }
        if self.hidden < 1 || self.gru_hidden < 1 {
            return field("hidden", "widths must be positive");
        }
        if !(self.tau.is_finite() && 0.0 < self.tau) {
            return field("tau", "must be positive and finite");
        }
        if !(self.output_variance.is_finite() && 0.0 < self.output_variance) {
            return field("output_variance", "must be positive and finite");
        }
        for (name, weight) in [
            ("kl_weight", self.kl_weight),
            ("smoothness_weight", self.smoothness_weight),
            ("sharpness_weight", self.sharpness_weight),
            ("sparsity_weight", self.sparsity_weight),
            ("membership_information_weight", self.membership_information_weight),
        ] {
            if !(0.0..=1e6).contains(&weight) {
                return field(name, "must be finite and not negative, at most 1e6");
            }
        }
        // Sizes a model could be built with on one machine: widths and counts past
        // these would not fit in memory (the pairwise parts grow with their square).
        ConfigError::check_range("edge_types", self.edge_types, 2..=64)?;
        ConfigError::check_range("hyperedge_types", self.hyperedge_types, 2..=64)?;
        ConfigError::check_range("max_hyperedges", self.max_hyperedges, 1..=256)?;
        ConfigError::check_range("prediction_period", self.prediction_period, 1..=1000)?;
        ConfigError::check_range("hidden", self.hidden, 1..=4096)?;
        ConfigError::check_range("gru_hidden", self.gru_hidden, 1..=4096)?;
        ConfigError::check_positive("tau", self.tau, 1e6)?;
        ConfigError::check_positive("output_variance", self.output_variance, 1e6)?;
        Ok(())
    }
}

/// The paper's regularizer weight (NOTES.md section 1).
const REGULARIZER_WEIGHT: f64 = 0.001;

/// L_IM's weight in every variant with a group branch: ours, not the paper's (which has
/// no term on the memberships and whose hyperedges then take every agent into one,
/// BENCHMARKS "Where the groups go"); 30 is the weight validation ARI picked.
const MEMBERSHIP_INFORMATION_WEIGHT: f64 = 30.0;

impl ModelSection {
    /// A section with only the preset set.
    pub fn preset(preset: Preset) -> Self {
        Self { preset, ..Self::default() }
    }

    /// Every field resolved for data of `dataset` with `obs_len` / `pred_len` frames.
    pub fn resolve(&self, dataset: DatasetName, obs_len: usize, pred_len: usize) -> ModelConfig {
        use Inference::{Dynamic, None as Off, Static};
        let (pairwise, group, sm, sh, sp, attention) = match self.preset {
            Preset::Scg => (Static, Off, false, false, false, Attention::Learned),
            Preset::Shg => (Off, Static, false, false, false, Attention::Learned),
            Preset::ScgShg => (Static, Static, false, false, false, Attention::Learned),
            Preset::DcgDhg => (Dynamic, Dynamic, false, false, false, Attention::Learned),
            Preset::DcgDhgSm => (Dynamic, Dynamic, true, false, false, Attention::Learned),
            Preset::DcgDhgSmSh => (Dynamic, Dynamic, true, true, false, Attention::Learned),
            Preset::EqualAttention => (Dynamic, Dynamic, true, true, true, Attention::EqualHypergraph),
            Preset::Full => (Dynamic, Dynamic, true, true, true, Attention::Learned),
        };
        // NOTES.md section 1: per-dataset types, M, prediction period and encoding horizon.
        let (types, m, period, horizon) = match dataset {
            DatasetName::Synthetic => (3, 5, 1, 4),
            DatasetName::EthUcy => (3, 5, 4, 8),
            DatasetName::Sdd => (5, 8, 4, 8),
            DatasetName::Nba => (3, 5, 5, 5),
        };
        let weight = |on: bool| if on { REGULARIZER_WEIGHT } else { 0.0 };
        let group = self.group.unwrap_or(group);
        // Ours where there are hyperedges: one per node, and L_IM (the paper's loss alone
        // is `membership: independent, membership_information_weight: 0`).
        let (membership, information) = match group {
            Off => (Membership::Independent, 0.0),
            Static | Dynamic => (Membership::OneOf, MEMBERSHIP_INFORMATION_WEIGHT),
        };
        ModelConfig {
            preset: self.preset,
            pairwise: self.pairwise.unwrap_or(pairwise),
            group,
            attention: self.attention.unwrap_or(attention),
            membership: self.membership.unwrap_or(membership),
            edge_types: self.edge_types.unwrap_or(types),
            hyperedge_types: self.hyperedge_types.unwrap_or(types),
            max_hyperedges: self.max_hyperedges.unwrap_or(m),
            prediction_period: self.prediction_period.unwrap_or(period),
            static_decoding: self.static_decoding.unwrap_or(StaticDecoding::SlidingWindow),
            encoding_horizon: self.encoding_horizon.unwrap_or(horizon.min(obs_len)),
            hidden: self.hidden.unwrap_or(128),
            gru_hidden: self.gru_hidden.unwrap_or(128),
            tau: self.tau.unwrap_or(0.5),
            // The paper's L_Rec (Section IV-F), not NRI's sigma^2 = 5e-5.
            output_variance: self.output_variance.unwrap_or(0.5),
            kl_weight: self.kl_weight.unwrap_or(1.0),
            smoothness_weight: self.smoothness_weight.unwrap_or(weight(sm)),
            sharpness_weight: self.sharpness_weight.unwrap_or(weight(sh)),
            sparsity_weight: self.sparsity_weight.unwrap_or(weight(sp)),
            membership_information_weight: self.membership_information_weight.unwrap_or(information),
            obs_len,
            pred_len,
        }
    }
}

/// The `train` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Epochs, warm-up included (default 50).
    #[serde(default = "TrainConfig::default_epochs")]
    pub epochs: usize,
    /// Windows per batch (32).
    #[serde(default = "TrainConfig::default_batch_size")]
    pub batch_size: usize,
    /// Adam's initial learning rate (1e-3).
    #[serde(default = "TrainConfig::default_lr")]
    pub lr: f64,
    /// The learning rate is multiplied by this every `lr_step_epochs` epochs (0.85).
    #[serde(default = "TrainConfig::default_lr_decay")]
    pub lr_decay: f64,
    /// Epochs between two decays of the step scheduler. Left out: 1. The paper gives
    /// only "a step scheduler with a decay rate of 0.85" over 10k epochs, which cannot
    /// mean every epoch there; it is silent on the step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lr_step_epochs: Option<usize>,
    /// Epochs of the warm-up stage, which trains the static pairwise parts only.
    /// Left out: min(20, epochs / 4) (NOTES.md: about 20 epochs); 0 disables it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warmup_epochs: Option<usize>,
    /// Per-parameter gradient norm clip, burn's `GradientClippingConfig::Norm` (1.0; 0 disables).
    #[serde(default = "TrainConfig::default_grad_clip")]
    pub grad_clip: f64,
    /// Random rotation augmentation of training windows (true).
    #[serde(default = "TrainConfig::default_rotate")]
    pub rotate: bool,
    /// Cut each batch into sub-batches of similar agent counts when that saves padded
    /// pair work ([`split`](super::split)): the same loss and gradient, Gumbel noise drawn
    /// per sub-batch (true; false trains each batch in one pass, as before 2026-12-16).
    #[serde(default = "TrainConfig::default_split_batches")]
    pub split_batches: bool,
    /// At most this many batches per epoch, for quick runs (0: all).
    #[serde(default)]
    pub max_batches_per_epoch: usize,
    /// At most this many validation batches per epoch (0: all; left out: the
    /// dataset's budget, [`DatasetName::eval_windows`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_val_batches: Option<usize>,
    /// Early stopping: training ends once this many epochs have passed since the best
    /// validation minADE (warm-up epochs never count as best). Left out: every epoch is
    /// trained. The paper states no stopping rule; the best validation epoch is what is kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patience: Option<usize>,
}

impl TrainConfig {
    fn default_epochs() -> usize {
        50
    }

    fn default_batch_size() -> usize {
        32
    }

    fn default_lr() -> f64 {
        1e-3
    }

    fn default_lr_decay() -> f64 {
        0.85
    }

    fn default_grad_clip() -> f64 {
        1.0
    }

    fn default_rotate() -> bool {
        true
    }

    fn default_split_batches() -> bool {
        true
    }

    /// The learning rate of 0-based `epoch`: `lr * lr_decay^(epoch / lr_step_epochs)`.
    pub fn lr_at(&self, epoch: usize) -> f64 {
        let steps = epoch / self.lr_step_epochs.unwrap_or(1).max(1);
        self.lr * self.lr_decay.powi(i32::try_from(steps).unwrap_or(i32::MAX))
    }

    /// The warm-up epochs in effect.
    pub fn warmup(&self) -> usize {
        self.warmup_epochs.unwrap_or((self.epochs / 4).min(20))
    }

    /// Checks ranges; field paths are relative to the section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_range("epochs", self.epochs, 1..=100_000)?;
        ConfigError::check_range("batch_size", self.batch_size, 1..=65_536)?;
        ConfigError::check_positive("lr", self.lr, 10.0)?;
        if !(self.lr_decay.is_finite() && 0.0 < self.lr_decay && self.lr_decay <= 1.0) {
            return Err(ConfigError::field("lr_decay", "must be in (0, 1]"));
        }
        if self.lr_step_epochs == Some(0) {
            return Err(ConfigError::field("lr_step_epochs", "must be at least 1"));
        }
        if !(0.0..=1e6).contains(&self.grad_clip) {
            return Err(ConfigError::field("grad_clip", "must be finite and not negative, at most 1e6"));
        }
        if let Some(step) = self.lr_step_epochs {
            ConfigError::check_range("lr_step_epochs", step, 1..=100_000)?;
        }
        ConfigError::check_range("max_batches_per_epoch", self.max_batches_per_epoch, 0..=1_000_000_000)?;
        if let Some(batches) = self.max_val_batches {
            ConfigError::check_range("max_val_batches", batches, 0..=1_000_000_000)?;
        }
        if let Some(patience) = self.patience {
            ConfigError::check_range("patience", patience, 1..=100_000)?;
        }
        if self.epochs < self.warmup() {
            return Err(ConfigError::field("warmup_epochs", "must not exceed epochs"));
        }
        Ok(())
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: Self::default_epochs(),
            batch_size: Self::default_batch_size(),
            lr: Self::default_lr(),
            lr_decay: Self::default_lr_decay(),
            lr_step_epochs: None,
            warmup_epochs: None,
            grad_clip: Self::default_grad_clip(),
            rotate: Self::default_rotate(),
            split_batches: Self::default_split_batches(),
            max_batches_per_epoch: 0,
            max_val_batches: None,
            patience: None,
        }
    }
}

/// The `eval` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Samples K per agent for minADE_K / minFDE_K (20).
    #[serde(default = "EvalConfig::default_samples")]
    pub samples: usize,
    /// Windows per evaluation batch (16; K samples multiply its memory).
    #[serde(default = "EvalConfig::default_batch_size")]
    pub batch_size: usize,
    /// At most this many test batches (0: all; left out: the dataset's budget,
    /// [`DatasetName::eval_windows`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_batches: Option<usize>,
    /// Draws each sample's positions from the predicted Gaussian N(mu, sigma^2 I)
    /// with this sigma (in the data's unit, per step, fed back into the sliding
    /// window), so samples differ through relations and outputs jointly. Left out: the
    /// samples are the means, as NRI evaluates, and differ only by their sampled
    /// relations. The training variance (`model.output_variance`) sets L_Rec's weight,
    /// not a calibrated spread, so it is not used here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_sigma: Option<f64>,
    /// Picks `output_sigma` on validation windows instead: after training,
    /// the best checkpoint's validation minADE_K is measured with the means and with
    /// each of these sigmas (at most 16), and the best is used on test
    /// (`selected_output_sigma`, 0 for the means). Never picked on test.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub output_sigma_candidates: Vec<f64>,
}

impl EvalConfig {
    fn default_samples() -> usize {
        20
    }

    fn default_batch_size() -> usize {
        16
    }

    /// Checks ranges; field paths are relative to the section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=100).contains(&self.samples) {
            return Err(ConfigError::field("samples", "must be in 1..=100"));
        }
        ConfigError::check_range("batch_size", self.batch_size, 1..=65_536)?;
        if let Some(batches) = self.max_batches {
            ConfigError::check_range("max_batches", batches, 0..=1_000_000_000)?;
        }
        let bad = |sigma: &f64| !(0.0 < *sigma && *sigma <= 1e6);
        if self.output_sigma.as_ref().is_some_and(bad) {
            return Err(ConfigError::field("output_sigma", "must be finite and positive"));
        }
        if self.output_sigma_candidates.iter().any(bad) || 16 < self.output_sigma_candidates.len() {
            return Err(ConfigError::field("output_sigma_candidates", "at most 16 values, each finite and positive"));
        }
        if self.output_sigma.is_some() && !self.output_sigma_candidates.is_empty() {
            return Err(ConfigError::field(
                "output_sigma_candidates",
                "give output_sigma or candidates to pick it from, not both",
            ));
        }
        Ok(())
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            samples: Self::default_samples(),
            batch_size: Self::default_batch_size(),
            max_batches: None,
            output_sigma: None,
            output_sigma_candidates: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(preset: Preset, expect: (Inference, Inference, Attention, [f64; 3])) {
        let config = ModelSection::preset(preset).resolve(DatasetName::EthUcy, 8, 12);
        let got = (
            config.pairwise,
            config.group,
            config.attention,
            [config.smoothness_weight, config.sharpness_weight, config.sparsity_weight],
        );
        assert_eq!(got, expect, "{preset:?}");
        config.validate().expect("presets are valid");
    }

    #[test]
    fn presets_set_the_paper_variants() {
        use Inference::{Dynamic as D, None as N, Static as S};
        let (l, e, w) = (Attention::Learned, Attention::EqualHypergraph, REGULARIZER_WEIGHT);
        check(Preset::Scg, (S, N, l, [0.0; 3]));
        check(Preset::Shg, (N, S, l, [0.0; 3]));
        check(Preset::ScgShg, (S, S, l, [0.0; 3]));
        check(Preset::DcgDhg, (D, D, l, [0.0; 3]));
        check(Preset::DcgDhgSm, (D, D, l, [w, 0.0, 0.0]));
        check(Preset::DcgDhgSmSh, (D, D, l, [w, w, 0.0]));
        check(Preset::EqualAttention, (D, D, e, [w, w, w]));
        check(Preset::Full, (D, D, l, [w, w, w]));
    }

    #[test]
    fn hyperedges_default_to_ours_and_the_paper_is_two_overrides_away() {
        use Preset::*;
        for preset in [Shg, ScgShg, DcgDhg, DcgDhgSm, DcgDhgSmSh, EqualAttention, Full] {
            let config = ModelSection::preset(preset).resolve(DatasetName::Synthetic, 8, 12);
            let got = (config.membership, config.membership_information_weight);
            assert_eq!(got, (Membership::OneOf, MEMBERSHIP_INFORMATION_WEIGHT), "{preset:?}");
        }
        let pairwise_only = ModelSection::preset(Scg).resolve(DatasetName::Synthetic, 8, 12);
        assert_eq!(
            (pairwise_only.membership, pairwise_only.membership_information_weight),
            (Membership::Independent, 0.0)
        );
        let paper: ModelSection = serde_json::from_value(serde_json::json!({
            "preset": "full", "membership": "independent", "membership_information_weight": 0.0
        }))
        .expect("valid section");
        let paper = paper.resolve(DatasetName::Synthetic, 8, 12);
        assert_eq!((paper.membership, paper.membership_information_weight), (Membership::Independent, 0.0));
        // A group branch switched on by an override gets ours too.
        let with_group: ModelSection =
            serde_json::from_value(serde_json::json!({ "preset": "scg", "group": "dynamic" })).expect("valid section");
        assert_eq!(with_group.resolve(DatasetName::Synthetic, 8, 12).membership, Membership::OneOf);
    }

    #[test]
    fn overrides_win_over_presets_and_dataset_defaults() {
        let section: ModelSection =
            serde_json::from_value(serde_json::json!({ "preset": "scg", "group": "dynamic", "max_hyperedges": 11 }))
                .expect("valid section");
        let config = section.resolve(DatasetName::Sdd, 8, 12);
        assert_eq!((config.pairwise, config.group), (Inference::Static, Inference::Dynamic));
        assert_eq!((config.max_hyperedges, config.edge_types, config.prediction_period), (11, 5, 4));
        assert_eq!((config.period(), config.n_periods()), (4, 3));
        let synthetic = ModelSection::default().resolve(DatasetName::Synthetic, 8, 12);
        assert_eq!((synthetic.encoding_horizon, synthetic.period(), synthetic.n_periods()), (4, 1, 12));
        // Static variants slide the same window (relations kept), unless decoded in one shot.
        let static_only = ModelSection::preset(Preset::Scg).resolve(DatasetName::EthUcy, 8, 12);
        assert_eq!((static_only.period(), static_only.n_periods()), (4, 3));
        let one_shot =
            ModelSection { static_decoding: Some(StaticDecoding::OneShot), ..ModelSection::preset(Preset::Scg) };
        let one_shot = one_shot.resolve(DatasetName::EthUcy, 8, 12);
        assert_eq!((one_shot.period(), one_shot.n_periods()), (12, 1));
        // A checkpoint's config from before the field decodes as it was trained.
        let mut old = serde_json::to_value(&static_only).expect("serializes");
        old.as_object_mut().expect("an object").remove("static_decoding");
        let old: ModelConfig = serde_json::from_value(old).expect("an old checkpoint's config");
        assert_eq!(old.static_decoding, StaticDecoding::OneShot);
    }

    #[test]
    fn it_refuses_unknown_fields_and_bad_values() {
        let err = serde_json::from_value::<ModelSection>(serde_json::json!({ "hiden": 3 })).expect_err("typo");
        assert!(err.to_string().contains("unknown field `hiden`"), "{err}");
        let mut config = ModelSection::default().resolve(DatasetName::EthUcy, 8, 12);
        config.encoding_horizon = 9;
        assert_eq!(config.validate().expect_err("too long").field.as_deref(), Some("encoding_horizon"));
        config.encoding_horizon = 8;
        config.pairwise = Inference::None;
        config.group = Inference::None;
        assert_eq!(config.validate().expect_err("nothing on").field.as_deref(), Some("group"));
        let train = TrainConfig { epochs: 2, warmup_epochs: Some(3), ..TrainConfig::default() };
        assert_eq!(train.validate().expect_err("warm-up too long").field.as_deref(), Some("warmup_epochs"));
        for sigma in [0.0, -1.0, f64::NAN] {
            let eval = EvalConfig { output_sigma: Some(sigma), ..EvalConfig::default() };
            assert_eq!(eval.validate().expect_err("bad sigma").field.as_deref(), Some("output_sigma"));
        }
        let train = TrainConfig { lr_step_epochs: Some(0), ..TrainConfig::default() };
        assert_eq!(train.validate().expect_err("step 0").field.as_deref(), Some("lr_step_epochs"));
        let every = TrainConfig { lr: 1.0, lr_decay: 0.5, ..TrainConfig::default() };
        assert_eq!((every.lr_at(0), every.lr_at(1), every.lr_at(3)), (1.0, 0.5, 0.125));
        let stepped = TrainConfig { lr_step_epochs: Some(2), ..every };
        assert_eq!((stepped.lr_at(1), stepped.lr_at(2), stepped.lr_at(5)), (1.0, 0.5, 0.25));
        assert_eq!(TrainConfig { epochs: 1, ..TrainConfig::default() }.warmup(), 0);
        assert_eq!(TrainConfig::default().warmup(), 12);
    }
}
