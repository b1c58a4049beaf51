//! The policy and value network of Section V: entity embedding, human-human/obstacle and robot-human/obstacle attention, GRU, actor and critic.
//! Section V "Attention Modules" (eqs. Q/K/V_HHO, Q/V_RHO, K_RHO) and "Policy and Value Estimation" (h^t = GRU(h^{t-1}, [v_RHO, h_R])).
//!
//! One step, for each row of a batch (an environment):
//! 1. Each entity's features x~ (current and predicted positions relative to the robot,
//!    optionally their clearances, radius, obstacle flag) pass an MLP
//!    `14 (20 with clearances) -> entity_hidden -> attention_width` (ReLU
//!    after each layer, CrowdNav++'s reading of the paper's "linear layers").
//! 2. Human-human/obstacle attention: Q, K, V = linear maps of that embedding, scaled
//!    dot-product attention with `attention_heads` heads over the entities that the
//!    `pair_mask` allows (obstacle-obstacle weights are zero), then
//!    `Linear(attention_width -> entity_width)` and ReLU: v_HHO. torch's
//!    `MultiheadAttention` (CrowdNav++) has an output projection too; it is folded into
//!    that Linear, since two linear maps in a row are one.
//! 3. Robot embedding h_R = ReLU(Linear(w_t)) (the ReLU is CrowdNav++'s).
//! 4. Robot-human/obstacle attention, single head, as the paper writes it: query
//!    `W_Q v_HHO` and value `W_V v_HHO` per entity, key `W_K h_R` from the robot; the
//!    score of entity i is `q_i . k / sqrt(robot_attention_width)` (CrowdNav++'s extra
//!    factor n_humans is a quirk, not copied), softmax over the visible entities, and
//!    v_RHO = sum_i a_i v_i. CrowdNav++ uses the embeddings themselves as values; the
//!    paper's W_V is kept.
//! 5. h^t = GRU(h^{t-1}, [v_RHO, h_R]) with hidden width `gru_hidden`; the state is
//!    multiplied by (1 - reset) before the step, so a row whose episode ended starts
//!    from zeros. CrowdNav++ first maps v_RHO and h_R to 64 each; the paper feeds the
//!    concatenation directly, and so do we.
//! 6. Actor: `head_layers` x [Linear, tanh] then Linear -> 2, the mean of a diagonal
//!    Gaussian whose log-std is a state-independent parameter; critic: the same tower
//!    then Linear -> 1. The paper says only "a fully connected layer"; the towers are
//!    CrowdNav++'s. CrowdNav++'s Linear(128 -> 256) after the GRU is left out: the
//!    towers' first layer reads the GRU state directly.
//!
//! Masking never yields NaN: a masked score is replaced by [`MASK_FILL`] before the
//! row maximum (so the maximum is over attended entries), and its weight is then
//! multiplied by exactly 0, so a masked entity contributes exactly nothing whatever
//! its (finite) features. A row with nothing to attend gets all-zero weights instead
//! of NaN (the inputs promise there is none; see [`PolicyNet::forward_step`]).
//!
//! Initialisation follows CrowdNav++: orthogonal weights with gain sqrt(2) and zero
//! biases for the entity MLP, the Linear after the attention, the robot embedding and
//! the actor/critic towers; gain 1 for the actor mean (CleanRL uses 0.01) and the critic
//! output; orthogonal gain 1 per gate for the GRU's input and hidden weights, zero
//! biases. The attention's query, key and value maps keep burn's default (Kaiming
//! uniform, as PyTorch's `Linear` default, which CrowdNav++ leaves there).
//!
//! Parameter counts (`parameter_counts_of_the_presets` prints them): `crowdnav`
//! 1,532,933, dominated by the three 512 x 512 attention maps (787,968) applied to
//! every entity of every row; `compact` 159,237 (its entity rows with clearances; 158,853
//! with offsets only), of which the GRU (input 128, hidden 128) is 99,072.

use burn::module::{Module, Param};
use burn::nn::{Gru, GruConfig, Initializer, Linear, LinearConfig};
use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::job::ConfigError;
use crate::tensor::fused::{self, GruLayer, dense};

use super::features::EntityFeatures;
pub use super::features::ROBOT_FEATURES;
pub use super::rollout::ACTION_DIM;

/// Forecast positions per entity row: the environment's `predict_steps` must be this.
pub const PREDICTED_POSITIONS: usize = 5;
/// The score given to a masked attention entry before the softmax: far below any
/// real score (scores are O(10) at most), so the row maximum is over attended
/// entries; the masked weight is then zeroed exactly. burn's `MultiHeadAttention`
/// uses -1e4 and CrowdNav++ -1e9.
pub const MASK_FILL: f32 = -1e9;

/// The network's sizes (Section V states none; the presets are CrowdNav++'s and a
/// compact one). A config gives every size, a preset's name (`policy: compact`), or a
/// preset with some fields changed (`policy: {preset: compact, mean_bound: null}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, try_from = "serde_json::Value")]
pub struct PolicyConfig {
    /// Width of the hidden layer of the entity MLP `14 -> entity_hidden -> attention_width`.
    pub entity_hidden: usize,
    /// Width of the entity embedding x~ and of the human-human/obstacle attention's
    /// queries, keys and values.
    pub attention_width: usize,
    /// Heads of the human-human/obstacle attention (the paper: 8); must divide
    /// `attention_width`.
    pub attention_heads: usize,
    /// Width of v_HHO, the entity embedding after that attention (its Linear + ReLU).
    pub entity_width: usize,
    /// Width of the robot embedding h_R = ReLU(Linear(w_t)).
    pub robot_width: usize,
    /// Width of the single-head robot-human/obstacle attention's query and key.
    pub robot_attention_width: usize,
    /// Hidden width of the GRU (CrowdNav++: 128).
    pub gru_hidden: usize,
    /// Width of each tanh layer of the actor and critic towers.
    pub head_width: usize,
    /// Number of tanh layers in each of the actor and critic towers (at least 1).
    pub head_layers: usize,
    /// Initial value of the state-independent log-std of each action dimension
    /// (CrowdNav++: 0, a standard deviation of 1 m/s before the env rescales the action).
    pub log_std_init: f64,
    /// What each entity row holds: offsets (CrowdNav++'s) or offsets and clearances (ours,
    /// the default).
    pub entity_features: EntityFeatures,
    /// A bound b on the actor mean's norm, m/s: the mean becomes `b tanh(|m|) m / |m|`
    /// (ours; `null`, CrowdNav++'s, leaves it unbounded). The env clips actions to v_max,
    /// so an unbounded mean can outgrow the noise instead of the noise shrinking: at a
    /// sigma of 0.9 m/s the mean's norm grew from 1.9 to 7.4 m/s over 2e6 env steps and
    /// the robot drove at full speed only (BENCHMARKS stage 11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_bound: Option<f64>,
}

impl PolicyConfig {
    /// CrowdNav++'s sizes (RL.md): entity MLP 14 -> 128 -> 512, 8 heads of width 512,
    /// Linear 512 -> 256, robot embedding 256, robot-entity attention 64, GRU 128,
    /// actor and critic 2 x 256 tanh.
    pub fn crowdnav() -> Self {
        Self {
            entity_hidden: 128,
            attention_width: 512,
            attention_heads: 8,
            entity_width: 256,
            robot_width: 256,
            robot_attention_width: 64,
            gru_hidden: 128,
            head_width: 256,
            head_layers: 2,
            log_std_init: 0.0,
            entity_features: EntityFeatures::Offsets,
            mean_bound: None,
        }
    }

    /// A much smaller network (the paper states no sizes; its withdrawn code used
    /// 2 x 64 heads, RL.md): width 64 throughout, 8 heads of 8, GRU 128, actor and
    /// critic 2 x 64 tanh, entity rows with clearances (ours). The default.
    pub fn compact() -> Self {
        Self {
            entity_hidden: 64,
            attention_width: 64,
            attention_heads: 8,
            entity_width: 64,
            robot_width: 64,
            robot_attention_width: 64,
            gru_hidden: 128,
            head_width: 64,
            head_layers: 2,
            log_std_init: 0.0,
            entity_features: EntityFeatures::Clearance,
            mean_bound: None,
        }
    }

    /// Inputs of the entity MLP: the width of an entity row.
    pub fn entity_inputs(&self) -> usize {
        self.entity_features.width(PREDICTED_POSITIONS)
    }

    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let widths = [
            ("entity_hidden", self.entity_hidden),
            ("attention_width", self.attention_width),
            ("attention_heads", self.attention_heads),
            ("entity_width", self.entity_width),
            ("robot_width", self.robot_width),
            ("robot_attention_width", self.robot_attention_width),
            ("gru_hidden", self.gru_hidden),
            ("head_width", self.head_width),
            ("head_layers", self.head_layers),
        ];
        for (name, value) in widths {
            if value == 0 {
                return Err(ConfigError::field(name, "must be at least 1"));
            }
            if 65_536 < value {
                return Err(ConfigError::field(name, "must be at most 65536"));
            }
        }
        if !self.attention_width.is_multiple_of(self.attention_heads) {
            return Err(ConfigError::field("attention_heads", "must divide attention_width"));
        }
        if 16 < self.head_layers {
            return Err(ConfigError::field("head_layers", "must be at most 16"));
        }
        if !self.log_std_init.is_finite() || 5.0 < self.log_std_init.abs() {
            return Err(ConfigError::field("log_std_init", "must be finite and in [-5, 5]"));
        }
        if let Some(bound) = self.mean_bound {
            ConfigError::check_positive("mean_bound", bound, 100.0)?;
        }
        Ok(())
    }
}

/// Every size, as [`PolicyConfig`]'s fields.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Sizes {
    entity_hidden: usize,
    attention_width: usize,
    attention_heads: usize,
    entity_width: usize,
    robot_width: usize,
    robot_attention_width: usize,
    gru_hidden: usize,
    head_width: usize,
    head_layers: usize,
    log_std_init: f64,
    #[serde(default)]
    entity_features: EntityFeatures,
    #[serde(default)]
    mean_bound: Option<f64>,
}

/// A preset and the fields that replace its values, as [`PolicyConfig`]'s fields.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PresetWith {
    preset: String,
    entity_hidden: Option<usize>,
    attention_width: Option<usize>,
    attention_heads: Option<usize>,
    entity_width: Option<usize>,
    robot_width: Option<usize>,
    robot_attention_width: Option<usize>,
    gru_hidden: Option<usize>,
    head_width: Option<usize>,
    head_layers: Option<usize>,
    log_std_init: Option<f64>,
    entity_features: Option<EntityFeatures>,
    /// Absent keeps the preset's bound; `null` removes it.
    #[serde(default, deserialize_with = "present")]
    mean_bound: Option<Option<f64>>,
}

/// A field that is present, `null` included (`Some(None)`), as against absent (`None`).
fn present<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(field: D) -> Result<Option<T>, D::Error> {
    T::deserialize(field).map(Some)
}

impl PresetWith {
    /// The preset with every given field replaced.
    fn resolve(self) -> Result<PolicyConfig, String> {
        let base = PolicyConfig::preset(&self.preset)?;
        Ok(PolicyConfig {
            entity_hidden: self.entity_hidden.unwrap_or(base.entity_hidden),
            attention_width: self.attention_width.unwrap_or(base.attention_width),
            attention_heads: self.attention_heads.unwrap_or(base.attention_heads),
            entity_width: self.entity_width.unwrap_or(base.entity_width),
            robot_width: self.robot_width.unwrap_or(base.robot_width),
            robot_attention_width: self.robot_attention_width.unwrap_or(base.robot_attention_width),
            gru_hidden: self.gru_hidden.unwrap_or(base.gru_hidden),
            head_width: self.head_width.unwrap_or(base.head_width),
            head_layers: self.head_layers.unwrap_or(base.head_layers),
            log_std_init: self.log_std_init.unwrap_or(base.log_std_init),
            entity_features: self.entity_features.unwrap_or(base.entity_features),
            mean_bound: self.mean_bound.unwrap_or(base.mean_bound),
        })
    }
}

impl TryFrom<serde_json::Value> for PolicyConfig {
    type Error = String;

    /// A preset's name, a preset with changed fields, or every size (serde's own message
    /// names a missing or unknown one).
    fn try_from(spec: serde_json::Value) -> Result<Self, String> {
        match spec {
            serde_json::Value::String(name) => Self::preset(&name),
            serde_json::Value::Object(fields) if fields.contains_key("preset") => {
                serde_json::from_value::<PresetWith>(serde_json::Value::Object(fields))
                    .map_err(|err| err.to_string())?
                    .resolve()
            }
            sizes => serde_json::from_value::<Sizes>(sizes)
                .map_err(|err| format!("{err} (give every size, or a `preset` whose fields to change)"))
                .map(|s| Self {
                    entity_hidden: s.entity_hidden,
                    attention_width: s.attention_width,
                    attention_heads: s.attention_heads,
                    entity_width: s.entity_width,
                    robot_width: s.robot_width,
                    robot_attention_width: s.robot_attention_width,
                    gru_hidden: s.gru_hidden,
                    head_width: s.head_width,
                    head_layers: s.head_layers,
                    log_std_init: s.log_std_init,
                    entity_features: s.entity_features,
                    mean_bound: s.mean_bound,
                }),
        }
    }
}

impl PolicyConfig {
    /// The preset called `name`.
    fn preset(name: &str) -> Result<Self, String> {
        match name {
            "crowdnav" => Ok(Self::crowdnav()),
            "compact" => Ok(Self::compact()),
            other => Err(format!("unknown policy preset {other:?} (crowdnav | compact)")),
        }
    }

    /// The preset these sizes are, if any (`compact`, `crowdnav`).
    pub fn preset_name(&self) -> Option<&'static str> {
        [("compact", Self::compact()), ("crowdnav", Self::crowdnav())]
            .into_iter()
            .find_map(|(name, preset)| (preset == *self).then_some(name))
    }
}

impl Default for PolicyConfig {
    /// [`PolicyConfig::compact`]: on two-core workers it is ahead per second of training
    /// and within the seeds' spread per env step (BENCHMARKS "Compact against crowdnav").
    fn default() -> Self {
        Self::compact()
    }
}

/// A Linear layer with orthogonal weights of `gain` and zero bias (CrowdNav++'s init).
fn orthogonal_linear(d_input: usize, d_output: usize, gain: f64, device: &Device) -> Linear {
    Linear {
        weight: Initializer::Orthogonal { gain }.init_with([d_input, d_output], Some(d_input), Some(d_output), device),
        bias: Some(Initializer::Zeros.init([d_output], device)),
    }
}

/// A tower of `layers` [Linear, tanh] layers `d_input -> width -> ... -> width`.
fn tower(d_input: usize, width: usize, layers: usize, device: &Device) -> Vec<Linear> {
    let gain = std::f64::consts::SQRT_2;
    (0..layers).map(|layer| orthogonal_linear(if layer == 0 { d_input } else { width }, width, gain, device)).collect()
}

/// Softmax over the last axis restricted to the `attend` entries: masked scores
/// become [`MASK_FILL`] before the (detached) row maximum, their exponentials are
/// multiplied by exactly 0, and a row with nothing to attend gives zeros, not NaN.
///
/// # Shapes
/// - `scores`, `attend`: `[..., k]` -> `[..., k]`
pub fn masked_softmax<const D: usize>(scores: Tensor<D>, attend: Tensor<D, Bool>) -> Tensor<D> {
    let filled = scores.mask_fill(attend.clone().bool_not(), MASK_FILL);
    let max = filled.clone().detach().max_dim(D - 1);
    let e = (filled - max).exp() * attend.float();
    // A row with an attended entry sums to >= 1 (its maximum gives exp(0)), where
    // adding 1e-30 changes nothing in f32; an empty row gives 0 / 1e-30 = 0.
    let total = e.clone().sum_dim(D - 1).add_scalar(1e-30);
    e / total
}

/// Where the present entities (those the robot attends: `mask` true) sit among a batch's
/// `rows * n` padded entity slots. The per-entity layers run on the present entities
/// only, then [`scatter`](Self::scatter) lays them out padded for the attention, the
/// absent slots zero: absent slots are masked as keys and unused as queries, so this
/// changes no output, only the cost.
pub struct Present {
    /// `[P]`: the flat slot `row * n + i` of each present entity, in slot order.
    slots: Tensor<1, Int>,
    /// `[rows * n]`: each slot's index among the present entities, or `P` (a zero row).
    positions: Tensor<1, Int>,
    rows: usize,
    n: usize,
    count: usize,
}

impl Present {
    /// The present entities of `mask` (`[rows, n]`).
    pub fn new(mask: &Tensor<2, Bool>) -> Self {
        let [rows, n] = mask.dims();
        let device = mask.device();
        let flags = mask.to_data().convert::<bool>();
        let flags = flags.as_slice::<bool>().expect("a bool mask");
        let count = flags.iter().filter(|&&present| present).count();
        let mut slots = Vec::with_capacity(count);
        let mut positions = Vec::with_capacity(flags.len());
        for (slot, &present) in flags.iter().enumerate() {
            match present {
                true => {
                    positions.push(slots.len() as i64);
                    slots.push(slot as i64);
                }
                false => positions.push(count as i64),
            }
        }
        Self {
            slots: Tensor::from_data(TensorData::new(slots, [count]), &device),
            positions: Tensor::from_data(TensorData::new(positions, [rows * n]), &device),
            rows,
            n,
            count,
        }
    }

    /// The present entities' rows of a padded `[rows, n, d]` tensor: `[P, d]`.
    pub fn gather(&self, padded: Tensor<3>) -> Tensor<2> {
        let d = padded.dims()[2];
        padded.reshape([self.rows * self.n, d]).select(0, self.slots.clone())
    }

    /// `[P, d]` rows laid out over the `rows * n` slots, absent slots zero: `[rows * n, d]`.
    pub fn scatter(&self, present: Tensor<2>) -> Tensor<2> {
        let [count, d] = present.dims();
        debug_assert_eq!(count, self.count, "one row per present entity");
        let zero = Tensor::zeros([1, d], &present.device());
        Tensor::cat(vec![present, zero], 0).select(0, self.positions.clone())
    }
}

/// The policy and value network. Should be created with [`PolicyNet::new`].
#[derive(Module, Debug)]
pub struct PolicyNet {
    /// Entity MLP, first layer `14 -> entity_hidden`.
    pub entity_in: Linear,
    /// Entity MLP, second layer `entity_hidden -> attention_width`: x~.
    pub entity_out: Linear,
    /// W^Q_HHO.
    pub hho_query: Linear,
    /// W^K_HHO.
    pub hho_key: Linear,
    /// W^V_HHO.
    pub hho_value: Linear,
    /// `attention_width -> entity_width` after the attention: v_HHO.
    pub hho_out: Linear,
    /// h_R = ReLU(Linear(w_t)).
    pub robot_embed: Linear,
    /// W^Q_RHO on v_HHO.
    pub rho_query: Linear,
    /// W^K_RHO on h_R.
    pub rho_key: Linear,
    /// W^V_RHO on v_HHO.
    pub rho_value: Linear,
    /// The GRU over `[v_RHO, h_R]`.
    pub gru: Gru,
    /// Actor tower (tanh).
    pub actor: Vec<Linear>,
    /// Actor mean `head_width -> 2`.
    pub actor_mean: Linear,
    /// Critic tower (tanh).
    pub critic: Vec<Linear>,
    /// Critic output `head_width -> 1`.
    pub critic_value: Linear,
    /// State-independent log-std of each action dimension, `[2]`.
    pub log_std: Param<Tensor<1>>,
    /// The sizes.
    #[module(skip)]
    pub config: PolicyConfig,
}

impl PolicyNet {
    /// A freshly initialised network (parameters from the device's seed), with the
    /// initialisation described in the module docs.
    ///
    /// # Panics
    /// If `config` does not validate.
    pub fn new(config: &PolicyConfig, device: &Device) -> Self {
        if let Err(err) = config.validate() {
            panic!("invalid policy config: {err}");
        }
        let relu_gain = std::f64::consts::SQRT_2;
        let gru_input = config.entity_width + config.robot_width;
        // reset_after = true matches PyTorch's GRU (STACK.md).
        let mut gru = GruConfig::new(gru_input, config.gru_hidden, true).with_reset_after(true).init(device);
        for gate in [&mut gru.update_gate, &mut gru.reset_gate, &mut gru.new_gate] {
            gate.input_transform = orthogonal_linear(gru_input, config.gru_hidden, 1.0, device);
            gate.hidden_transform = orthogonal_linear(config.gru_hidden, config.gru_hidden, 1.0, device);
        }
        let attention = |d_in, d_out| LinearConfig::new(d_in, d_out).init(device);
        Self {
            entity_in: orthogonal_linear(config.entity_inputs(), config.entity_hidden, relu_gain, device),
            entity_out: orthogonal_linear(config.entity_hidden, config.attention_width, relu_gain, device),
            hho_query: attention(config.attention_width, config.attention_width),
            hho_key: attention(config.attention_width, config.attention_width),
            hho_value: attention(config.attention_width, config.attention_width),
            hho_out: orthogonal_linear(config.attention_width, config.entity_width, relu_gain, device),
            robot_embed: orthogonal_linear(ROBOT_FEATURES, config.robot_width, relu_gain, device),
            rho_query: attention(config.entity_width, config.robot_attention_width),
            rho_key: attention(config.robot_width, config.robot_attention_width),
            rho_value: attention(config.entity_width, config.entity_width),
            gru,
            actor: tower(config.gru_hidden, config.head_width, config.head_layers, device),
            actor_mean: orthogonal_linear(config.head_width, ACTION_DIM, 1.0, device),
            critic: tower(config.gru_hidden, config.head_width, config.head_layers, device),
            critic_value: orthogonal_linear(config.head_width, 1, 1.0, device),
            log_std: Param::from_tensor(Tensor::full([ACTION_DIM], config.log_std_init, device)),
            config: config.clone(),
        }
    }

    /// A zero GRU state for `batch` rows.
    ///
    /// # Shapes
    /// - output: `[batch, gru_hidden]`
    pub fn initial_hidden(&self, batch: usize, device: &Device) -> Tensor<2> {
        Tensor::zeros([batch, self.config.gru_hidden], device)
    }

    /// The attention part: the GRU's input `[v_RHO, h_R]` of every row.
    ///
    /// # Shapes
    /// - `robot`: `[rows, 7]`; `entities`: `[rows, n, 14]`
    /// - `mask`: `[rows, n]`, true = visible (attend); `pair_mask`: `[rows, n, n]`,
    ///   `[r, i, j]` true when entity i may attend to entity j
    /// - output: `[rows, entity_width + robot_width]`
    pub fn encode(
        &self,
        robot: Tensor<2>,
        entities: Tensor<3>,
        mask: Tensor<2, Bool>,
        pair_mask: Tensor<3, Bool>,
    ) -> Tensor<2> {
        let present = Present::new(&mask);
        let v_hho = self.entity_attention(&present, entities, mask.clone(), pair_mask); // [P, entity_width]
        let h_r = relu(dense(&self.robot_embed, robot)); // [rows, robot_width]
        let v_rho = self.robot_attention(&present, v_hho, h_r.clone(), mask);
        Tensor::cat(vec![v_rho, h_r], 1) // [rows, entity_width + robot_width]
    }

    /// The human-human/obstacle attention (eq. Q_HHO, K_HHO, V_HHO): v_HHO of every
    /// present entity. Entity i attends to entity j where `pair_mask[i, j]` and `mask[j]` hold.
    ///
    /// # Shapes
    /// - `entities`: `[rows, n, 14]`; `mask`: `[rows, n]`; `pair_mask`: `[rows, n, n]`
    /// - output: `[P, entity_width]`, the present entities' rows in [`Present`]'s order
    pub fn entity_attention(
        &self,
        present: &Present,
        entities: Tensor<3>,
        mask: Tensor<2, Bool>,
        pair_mask: Tensor<3, Bool>,
    ) -> Tensor<2> {
        let [rows, n, _] = entities.dims();
        let width = self.config.attention_width;
        let heads = self.config.attention_heads;
        let d_head = width / heads;
        let x = present.gather(entities); // [P, 14]
        let x = relu(dense(&self.entity_out, relu(dense(&self.entity_in, x)))); // [P, width]
        // [rows, heads, n, d_head], absent slots zero
        let split = |t: Tensor<2>| present.scatter(t).reshape([rows, n, heads, d_head]).swap_dims(1, 2);
        let q = split(dense(&self.hho_query, x.clone()));
        let k = split(dense(&self.hho_key, x.clone()));
        let v = split(dense(&self.hho_value, x));
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((d_head as f64).sqrt()); // [rows, heads, n, n]
        // Keys are also restricted to visible entities, so an invisible entity feeds
        // no one even if `pair_mask` allowed it.
        let visible_keys = mask.unsqueeze_dim::<3>(1).expand([rows, n, n]); // [rows, n, n]
        let attend = pair_mask.bool_and(visible_keys).unsqueeze_dim::<4>(1).expand([rows, heads, n, n]); // [rows, heads, n, n]
        let weights = masked_softmax(scores, attend);
        let attended = weights.matmul(v).swap_dims(1, 2).reshape([rows, n, width]); // [rows, n, width]
        relu(dense(&self.hho_out, present.gather(attended))) // [P, entity_width]
    }

    /// The robot-human/obstacle attention (eqs. Q_RHO, V_RHO, K_RHO): v_RHO, the
    /// visible entities' values weighted by `softmax_i(q_i . k / sqrt(d))`.
    ///
    /// # Shapes
    /// - `v_hho`: `[P, entity_width]`; `h_r`: `[rows, robot_width]`; `mask`: `[rows, n]`
    /// - output: `[rows, entity_width]`
    pub fn robot_attention(
        &self,
        present: &Present,
        v_hho: Tensor<2>,
        h_r: Tensor<2>,
        mask: Tensor<2, Bool>,
    ) -> Tensor<2> {
        let [rows, n] = mask.dims();
        let entity_width = self.config.entity_width;
        let d_rho = self.config.robot_attention_width;
        let q = present.scatter(dense(&self.rho_query, v_hho.clone())).reshape([rows, n, d_rho]); // [rows, n, d_rho]
        let k = dense(&self.rho_key, h_r).unsqueeze_dim::<3>(2); // [rows, d_rho, 1]
        let scores = q.matmul(k).reshape([rows, n]).div_scalar((d_rho as f64).sqrt()); // [rows, n]
        let weights = masked_softmax(scores, mask); // [rows, n]
        let v = present.scatter(dense(&self.rho_value, v_hho)).reshape([rows, n, entity_width]); // [rows, n, entity_width]
        weights.unsqueeze_dim::<3>(1).matmul(v).reshape([rows, entity_width]) // [rows, entity_width]
    }

    /// One GRU step: the state is multiplied by `1 - reset` first, so rows with
    /// `reset = 1` step from zeros.
    ///
    /// # Shapes
    /// - `x`: `[rows, entity_width + robot_width]`; `hidden`: `[rows, gru_hidden]`;
    ///   `reset`: `[rows]`, 0 or 1
    /// - output: `[rows, gru_hidden]`
    pub fn recur(&self, x: Tensor<2>, hidden: Tensor<2>, reset: Tensor<1>) -> Tensor<2> {
        let [rows, d_input] = x.dims();
        let state = hidden * kept(reset);
        match fused::runs_on(&x.device()) {
            true => GruLayer::new(&self.gru).step(x, Some(state)),
            false => {
                let out = self.gru.forward(x.reshape([rows, 1, d_input]), Some(state)); // [rows, 1, gru_hidden]
                out.reshape([rows, self.config.gru_hidden]) // [rows, gru_hidden]
            }
        }
    }

    /// The GRU over `T` steps of `b` rows from `hidden`, `reset[t]` zeroing the state
    /// before step t; the states after every step, and the last. On flex the input products of all
    /// steps are one product ([`GruLayer::inputs`]), only the recurrent ones loop.
    ///
    /// # Shapes
    /// - `x`: `[T, b, entity_width + robot_width]`; `hidden`: `[b, gru_hidden]`; `reset`: `[T, b]`
    /// - output: `([T, b, gru_hidden], [b, gru_hidden])`
    fn recur_sequence(&self, x: Tensor<3>, hidden: Tensor<2>, reset: Tensor<2>) -> (Tensor<3>, Tensor<2>) {
        let [steps, batch, d_input] = x.dims();
        let resets = reset.chunk(steps, 0).into_iter().map(|reset_t| reset_t.reshape([batch]));
        let mut state = hidden;
        let mut states = Vec::with_capacity(steps);
        if !fused::runs_on(&x.device()) {
            for (x_t, reset_t) in x.chunk(steps, 0).into_iter().zip(resets) {
                state = self.recur(x_t.reshape([batch, d_input]), state, reset_t);
                states.push(state.clone());
            }
            return (Tensor::stack(states, 0), state);
        }
        let layer = GruLayer::new(&self.gru);
        let inputs = layer.inputs(x.reshape([steps * batch, d_input])); // [T * b, 3 gru_hidden]
        for (inputs_t, reset_t) in inputs.chunk(steps, 0).into_iter().zip(resets) {
            state = layer.step_from(inputs_t, Some(state * kept(reset_t))); // [b, gru_hidden]
            states.push(state.clone());
        }
        (Tensor::stack(states, 0), state)
    }

    /// Actor mean and critic value from GRU states.
    ///
    /// # Shapes
    /// - `hidden`: `[rows, gru_hidden]`
    /// - output: `(mean [rows, 2], value [rows])`
    pub fn heads(&self, hidden: Tensor<2>) -> (Tensor<2>, Tensor<1>) {
        let [rows, _] = hidden.dims();
        let actor = self.actor.iter().fold(hidden.clone(), |x, layer| tanh(dense(layer, x)));
        let critic = self.critic.iter().fold(hidden, |x, layer| tanh(dense(layer, x)));
        let value = dense(&self.critic_value, critic).reshape([rows]); // [rows]
        let mean = dense(&self.actor_mean, actor); // [rows, 2]
        let mean = match self.config.mean_bound {
            Some(bound) => bounded(mean, bound),
            None => mean,
        };
        (mean, value)
    }

    /// One time step for a batch of environments.
    ///
    /// `mask` must have a true entry in every row (the features pad with a dummy
    /// entity); `pair_mask` is and-ed with the visibility of the key entity, and a
    /// row left with nothing to attend (an obstacle with no visible human) gives a
    /// zero attention output, never NaN.
    ///
    /// # Shapes
    /// - `robot`: `[b, 7]`; `entities`: `[b, n, 14]`; `mask`: `[b, n]`; `pair_mask`: `[b, n, n]`
    /// - `hidden`: `[b, gru_hidden]`, the state before this step; `reset`: `[b]`, 1 where
    ///   the state is to be zeroed first (the previous step ended an episode)
    /// - output: `(mean [b, 2], log_std [2], value [b], hidden [b, gru_hidden])`
    #[cfg(test)]
    pub fn forward_step(
        &self,
        robot: Tensor<2>,
        entities: Tensor<3>,
        mask: Tensor<2, Bool>,
        pair_mask: Tensor<3, Bool>,
        hidden: Tensor<2>,
        reset: Tensor<1>,
    ) -> (Tensor<2>, Tensor<1>, Tensor<1>, Tensor<2>) {
        let x = self.encode(robot, entities, mask, pair_mask);
        let hidden = self.recur(x, hidden, reset);
        let (mean, value) = self.heads(hidden.clone());
        (mean, self.log_std.val(), value, hidden)
    }

    /// `T` time steps for a batch of environments from the state `hidden` before the
    /// first (PPO's replay of a stored rollout). The same values as calling
    /// [`forward_step`](Self::forward_step) `T` times (up to float rounding): the
    /// attention runs once over all `T * b` rows and only the GRU steps in a loop.
    ///
    /// # Shapes
    /// - `robot`: `[T, b, 7]`; `entities`: `[T, b, n, 14]`; `mask`: `[T, b, n]`;
    ///   `pair_mask`: `[T, b, n, n]`
    /// - `hidden`: `[b, gru_hidden]`; `reset`: `[T, b]`, `reset[t]` zeroes the state before step t
    /// - output: `(mean [T, b, 2], log_std [2], value [T, b], hidden [b, gru_hidden])`, the
    ///   last the state after step T - 1
    pub fn forward_sequence(
        &self,
        robot: Tensor<3>,
        entities: Tensor<4>,
        mask: Tensor<3, Bool>,
        pair_mask: Tensor<4, Bool>,
        hidden: Tensor<2>,
        reset: Tensor<2>,
    ) -> (Tensor<3>, Tensor<1>, Tensor<2>, Tensor<2>) {
        let [steps, batch, n, features] = entities.dims();
        let rows = steps * batch;
        let x = self.encode(
            robot.reshape([rows, ROBOT_FEATURES]), // [T * b, 7]
            entities.reshape([rows, n, features]), // [T * b, n, 14]
            mask.reshape([rows, n]),               // [T * b, n]
            pair_mask.reshape([rows, n, n]),       // [T * b, n, n]
        ); // [T * b, d]
        let d_input = x.dims()[1];
        let (states, state) = self.recur_sequence(x.reshape([steps, batch, d_input]), hidden, reset); // [T, b, gru_hidden], [b, gru_hidden]
        let (mean, value) = self.heads(states.reshape([rows, self.config.gru_hidden]));
        (
            mean.reshape([steps, batch, ACTION_DIM]), // [T, b, 2]
            self.log_std.val(),
            value.reshape([steps, batch]), // [T, b]
            state,
        )
    }
}

/// `1 - reset` as a column (`[rows]` -> `[rows, 1]`): the share of the state a row keeps.
fn kept(reset: Tensor<1>) -> Tensor<2> {
    reset.mul_scalar(-1.0).add_scalar(1.0).unsqueeze_dim::<2>(1)
}

/// `bound * tanh(r) * m / r` per row, r = |m| (smoothed at 0): the norm stays below
/// `bound`, the direction is m's, and near 0 it is m itself.
///
/// # Shapes
/// - `mean`: `[rows, 2]`
/// - output: `[rows, 2]`
fn bounded(mean: Tensor<2>, bound: f64) -> Tensor<2> {
    let norm = mean.clone().powi_scalar(2).sum_dim(1).add_scalar(1e-12).sqrt(); // [rows, 1]
    let scale = tanh(norm.clone()).div(norm).mul_scalar(bound); // [rows, 1]
    mean * scale
}

#[cfg(test)]
mod tests {
    use burn::module::ModuleVisitor;
    use burn::tensor::Gradients;
    use burn::tensor::{Distribution, TensorData};

    use super::*;
    use crate::tensor::device::training_device;

    const N: usize = 5;

    /// One step's inputs (see [`masks`]).
    struct Inputs {
        robot: Tensor<2>,
        entities: Tensor<3>,
        mask: Tensor<2, Bool>,
        pair_mask: Tensor<3, Bool>,
    }

    /// Row b: entities 0..3 humans (human 2 invisible in even rows), 3..5 obstacles.
    fn masks(batch: usize, device: &Device) -> (Tensor<2, Bool>, Tensor<3, Bool>) {
        let is_obstacle = |i: usize| 3 <= i;
        let mut mask: Vec<bool> = Vec::new();
        let mut pairs: Vec<bool> = Vec::new();
        for b in 0..batch {
            let visible: Vec<bool> = (0..N).map(|i| !(i == 2 && b % 2 == 0)).collect();
            mask.extend(&visible);
            for i in 0..N {
                for j in 0..N {
                    let both_obstacles = is_obstacle(i) && is_obstacle(j);
                    // An invisible row attends to itself only (never a fully false row).
                    let allowed = match visible[i] {
                        true => visible[j] && !both_obstacles,
                        false => i == j,
                    };
                    pairs.push(allowed);
                }
            }
        }
        (
            Tensor::from_data(TensorData::new(mask, [batch, N]), device),
            Tensor::from_data(TensorData::new(pairs, [batch, N, N]), device),
        )
    }

    /// Random inputs of the width `config`'s entity rows have.
    fn inputs(config: &PolicyConfig, batch: usize, device: &Device) -> Inputs {
        let (mask, pair_mask) = masks(batch, device);
        Inputs {
            robot: Tensor::random([batch, ROBOT_FEATURES], Distribution::Uniform(-2.0, 2.0), device),
            entities: Tensor::random([batch, N, config.entity_inputs()], Distribution::Uniform(-3.0, 3.0), device),
            mask,
            pair_mask,
        }
    }

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32")
    }

    fn max_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        values(a).iter().zip(values(b)).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
    }

    #[test]
    fn features_of_a_real_episode_feed_the_network() {
        use std::sync::Arc;

        use crate::nav::features::{FeatureBatch, FeatureLayout};
        use crate::sim::env::{EnvConfig, NavEnv};
        use crate::sim::forecast::ConstantVelocity;

        let config = EnvConfig::default();
        let policy = PolicyConfig::compact();
        let layout = FeatureLayout::new(30, config.predict_steps, policy.entity_features).expect("layout");
        assert_eq!(layout.entity_features(), policy.entity_inputs());
        let observations: Vec<_> = (0..3)
            .map(|seed| {
                let mut env = NavEnv::new(config.clone(), Arc::new(ConstantVelocity)).expect("valid");
                env.reset(seed).expect("resets")
            })
            .collect();
        let mut batch = FeatureBatch::new(layout, observations.len());
        batch.fill(&observations).expect("fits 30 entities");
        let device = Device::flex();
        let tensor =
            |data: &[f32], shape: Vec<usize>| Tensor::<3>::from_data(TensorData::new(data.to_vec(), shape), &device);
        let [b, n, f] = batch.entity_shape();
        let robot = Tensor::<2>::from_data(TensorData::new(batch.robot().to_vec(), batch.robot_shape()), &device);
        let entities = tensor(batch.entities(), vec![b, n, f]);
        let mask = Tensor::<2, Bool>::from_data(TensorData::new(batch.mask().to_vec(), batch.mask_shape()), &device);
        let pair_mask =
            Tensor::<3, Bool>::from_data(TensorData::new(batch.pair_mask().to_vec(), batch.pair_mask_shape()), &device);
        let net = PolicyNet::new(&policy, &device);
        let hidden = net.initial_hidden(b, &device);
        let (mean, _, value, hidden) =
            net.forward_step(robot, entities, mask, pair_mask, hidden, Tensor::zeros([b], &device));
        assert_eq!(mean.dims(), [b, 2]);
        assert!(values(mean).iter().chain(&values(value)).chain(&values(hidden)).all(|v| v.is_finite()));
    }

    #[test]
    fn output_shapes_of_both_presets() {
        let device = Device::flex();
        for config in [PolicyConfig::crowdnav(), PolicyConfig::compact()] {
            let net = PolicyNet::new(&config, &device);
            let batch = 3;
            let x = inputs(&config, batch, &device);
            let hidden = net.initial_hidden(batch, &device);
            let reset = Tensor::zeros([batch], &device);
            let (mean, log_std, value, hidden) =
                net.forward_step(x.robot, x.entities, x.mask, x.pair_mask, hidden, reset);
            assert_eq!(mean.dims(), [batch, 2]);
            assert_eq!(log_std.dims(), [2]);
            assert_eq!(value.dims(), [batch]);
            assert_eq!(hidden.dims(), [batch, config.gru_hidden]);
            assert!(values(mean).iter().chain(&values(value)).chain(&values(hidden)).all(|v| v.is_finite()));
            assert_eq!(values(log_std), vec![0.0, 0.0]);
        }
    }

    #[test]
    fn a_bounded_mean_keeps_its_direction_below_the_bound() {
        let device = Device::flex();
        let rows = Tensor::<2>::from_data(TensorData::new(vec![3.0f32, 4.0, 1e-4, 0.0, 0.0, 0.0], [3, 2]), &device);
        let got = values(bounded(rows, 2.0));
        let scale = 2.0 * 5.0f32.tanh() / 5.0;
        let want = [3.0 * scale, 4.0 * scale, 2e-4, 0.0, 0.0, 0.0];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?} against {want:?}");
        }
        // A network's means stay inside the bound whatever its inputs' scale.
        let config = PolicyConfig { mean_bound: Some(1.0), ..PolicyConfig::compact() };
        let net = PolicyNet::new(&config, &device);
        let x = inputs(&config, 8, &device);
        let entities = x.entities.mul_scalar(100.0);
        let hidden = net.initial_hidden(8, &device);
        let (mean, ..) = net.forward_step(x.robot, entities, x.mask, x.pair_mask, hidden, Tensor::zeros([8], &device));
        for row in values(mean).chunks(2) {
            assert!(row[0].hypot(row[1]) < 1.0, "{row:?}");
        }
    }

    #[test]
    fn parameter_counts_of_the_presets() {
        let device = Device::flex();
        let count = |config: &PolicyConfig| {
            let (e, w, o, r, a, g, t) = (
                config.entity_hidden,
                config.attention_width,
                config.entity_width,
                config.robot_width,
                config.robot_attention_width,
                config.gru_hidden,
                config.head_width,
            );
            let linear = |i: usize, o: usize| i * o + o;
            let tower = linear(g, t) + (config.head_layers - 1) * linear(t, t);
            linear(config.entity_inputs(), e)
                + linear(e, w)
                + 3 * linear(w, w)
                + linear(w, o)
                + linear(ROBOT_FEATURES, r)
                + linear(o, a)
                + linear(r, a)
                + linear(o, o)
                + 3 * (linear(o + r, g) + linear(g, g))
                + tower
                + linear(t, ACTION_DIM)
                + tower
                + linear(t, 1)
                + ACTION_DIM
        };
        let mut counts = Vec::new();
        for (name, config) in [("crowdnav", PolicyConfig::crowdnav()), ("compact", PolicyConfig::compact())] {
            let got = PolicyNet::new(&config, &device).num_params();
            assert_eq!(got, count(&config), "{name}");
            println!("{name}: {got} parameters");
            counts.push(got);
        }
        // The module docs quote these.
        assert_eq!(counts, vec![1_532_933, 159_237]);
    }

    #[test]
    fn an_invisible_entity_changes_nothing() {
        let device = Device::flex();
        for config in [PolicyConfig::compact(), PolicyConfig::crowdnav()] {
            let net = PolicyNet::new(&config, &device);
            let batch = 4;
            let x = inputs(&config, batch, &device);
            let f_in = config.entity_inputs();
            let hidden = Tensor::random([batch, config.gru_hidden], Distribution::Uniform(-1.0, 1.0), &device);
            let reset = Tensor::zeros([batch], &device);
            let run = |entities: Tensor<3>| {
                net.forward_step(
                    x.robot.clone(),
                    entities,
                    x.mask.clone(),
                    x.pair_mask.clone(),
                    hidden.clone(),
                    reset.clone(),
                )
            };
            let (mean, _, value, state) = run(x.entities.clone());
            // Entity 2 is invisible in even rows: give it arbitrary other features there.
            let mut changed = values(x.entities.clone());
            for b in (0..batch).step_by(2) {
                for f in 0..f_in {
                    changed[(b * N + 2) * f_in + f] = 37.0 * (f as f32 + 1.0) - 250.0 * b as f32;
                }
            }
            let changed = Tensor::from_data(TensorData::new(changed, [batch, N, f_in]), &device);
            let (mean2, _, value2, state2) = run(changed.clone());
            for b in (0..batch).step_by(2) {
                let row = |t: &Tensor<2>| values(t.clone().narrow(0, b, 1));
                assert_eq!(row(&mean), row(&mean2), "mean of row {b}");
                assert_eq!(row(&state), row(&state2), "hidden of row {b}");
                assert_eq!(values(value.clone())[b], values(value2.clone())[b], "value of row {b}");
            }
            // The same change in odd rows (entity 2 visible there) does change them.
            let mut visible_change = values(x.entities.clone());
            for f in 0..f_in {
                visible_change[(N + 2) * f_in + f] += 1.0;
            }
            let visible_change = Tensor::from_data(TensorData::new(visible_change, [batch, N, f_in]), &device);
            let (mean3, ..) = run(visible_change);
            assert_ne!(values(mean.narrow(0, 1, 1)), values(mean3.narrow(0, 1, 1)));
        }
    }

    #[test]
    fn obstacle_obstacle_pairs_are_masked() {
        // Obstacles 3 and 4 attend to the visible humans only: changing obstacle 4
        // leaves obstacle 3's v_HHO exactly as it was, and changes the humans' (they
        // attend to it).
        let device = Device::flex();
        let config = PolicyConfig::compact();
        let net = PolicyNet::new(&config, &device);
        let batch = 2;
        let x = inputs(&config, batch, &device);
        let present = Present::new(&x.mask);
        let v_hho = |entities: Tensor<3>| {
            let v = net.entity_attention(&present, entities, x.mask.clone(), x.pair_mask.clone());
            values(present.scatter(v)) // [batch * N, width], absent slots zero
        };
        let mut changed = values(x.entities.clone());
        for b in 0..batch {
            for f in 0..config.entity_inputs() {
                changed[(b * N + 4) * config.entity_inputs() + f] += 5.0;
            }
        }
        let changed = Tensor::from_data(TensorData::new(changed, [batch, N, config.entity_inputs()]), &device);
        let (before, after) = (v_hho(x.entities.clone()), v_hho(changed));
        let width = net.config.entity_width;
        let entity = |v: &[f32], b: usize, i: usize| v[(b * N + i) * width..][..width].to_vec();
        for b in 0..batch {
            assert_eq!(entity(&before, b, 3), entity(&after, b, 3), "obstacle 3 of row {b}");
            assert_ne!(entity(&before, b, 0), entity(&after, b, 0), "human 0 of row {b}");
        }
        // The attention weights themselves: zero between obstacles and towards the
        // invisible human, rows summing to 1, except the invisible human's own row,
        // which has nothing visible to attend (all zeros; its v_HHO is never read).
        let rows = batch;
        let scores = Tensor::<3>::random([rows, N, N], Distribution::Uniform(-30.0, 30.0), &device);
        let visible_keys = x.mask.clone().unsqueeze_dim::<3>(1).expand([rows, N, N]);
        let weights = values(masked_softmax(scores, x.pair_mask.clone().bool_and(visible_keys)));
        for b in 0..rows {
            for i in 0..N {
                let row = &weights[(b * N + i) * N..][..N];
                let sum: f32 = row.iter().sum();
                let want = if b % 2 == 0 && i == 2 { 0.0 } else { 1.0 };
                assert!((sum - want).abs() < 1e-5, "row {i} sums to {sum}");
                for (j, w) in row.iter().enumerate() {
                    if 3 <= i && 3 <= j {
                        assert_eq!(*w, 0.0, "obstacle {i} -> obstacle {j}");
                    }
                    if b % 2 == 0 && j == 2 && i != 2 {
                        assert_eq!(*w, 0.0, "entity {i} -> invisible human");
                    }
                }
            }
        }
    }

    #[test]
    fn a_fully_masked_row_gives_zeros_not_nan() {
        let device = Device::flex();
        let scores = Tensor::<2>::from_data([[1.0f32, 2.0, 3.0], [1e30, -1e30, 0.0]], &device);
        let attend = Tensor::<2, Bool>::from_data([[false, false, false], [true, false, true]], &device);
        let got = values(masked_softmax(scores, attend));
        assert_eq!(got[..3], [0.0, 0.0, 0.0]);
        assert_eq!(got[3..], [1.0, 0.0, 0.0]);
    }

    #[test]
    fn reset_equals_starting_from_zeros() {
        let device = Device::flex();
        let config = PolicyConfig::compact();
        let net = PolicyNet::new(&config, &device);
        let batch = 4;
        let x = inputs(&config, batch, &device);
        let stale = Tensor::random([batch, 128], Distribution::Uniform(-1.0, 1.0), &device);
        // Rows 0 and 3 reset; rows 1 and 2 carry the state on.
        let reset = Tensor::<1>::from_data([1.0f32, 0.0, 0.0, 1.0], &device);
        let step = |hidden: Tensor<2>, reset: Tensor<1>| {
            net.forward_step(x.robot.clone(), x.entities.clone(), x.mask.clone(), x.pair_mask.clone(), hidden, reset)
        };
        let (mean, _, value, hidden) = step(stale.clone(), reset);
        let (mean0, _, value0, hidden0) = step(net.initial_hidden(batch, &device), Tensor::zeros([batch], &device));
        let (mean_carry, _, _, hidden_carry) = step(stale, Tensor::zeros([batch], &device));
        for b in [0, 3] {
            assert_eq!(values(mean.clone().narrow(0, b, 1)), values(mean0.clone().narrow(0, b, 1)));
            assert_eq!(values(hidden.clone().narrow(0, b, 1)), values(hidden0.clone().narrow(0, b, 1)));
            assert_eq!(values(value.clone())[b], values(value0.clone())[b]);
        }
        for b in [1, 2] {
            assert_eq!(values(mean.clone().narrow(0, b, 1)), values(mean_carry.clone().narrow(0, b, 1)));
            assert_eq!(values(hidden.clone().narrow(0, b, 1)), values(hidden_carry.clone().narrow(0, b, 1)));
            assert_ne!(values(hidden.clone().narrow(0, b, 1)), values(hidden0.clone().narrow(0, b, 1)));
        }
    }

    #[test]
    fn forward_sequence_equals_stepping() {
        // The compact net on 4 x 3, and CrowdNav++'s on a PPO-sized 30 x 8 minibatch.
        for (config, steps, batch) in [(PolicyConfig::compact(), 4, 3), (PolicyConfig::crowdnav(), 30, 8)] {
            sequence_matches_steps(&config, steps, batch);
        }
    }

    fn sequence_matches_steps(config: &PolicyConfig, steps: usize, batch: usize) {
        let device = Device::flex();
        let net = PolicyNet::new(config, &device);
        let per_step: Vec<Inputs> = (0..steps).map(|_| inputs(config, batch, &device)).collect();
        // Episodes end here and there: row r resets before step t when (t + r) % 3 == 2.
        let resets: Vec<f32> =
            (0..steps).flat_map(|t| (0..batch).map(move |r| f32::from(u8::from((t + r) % 3 == 2)))).collect();
        let resets = Tensor::<2>::from_data(TensorData::new(resets, [steps, batch]), &device);
        let hidden0 = Tensor::random([batch, config.gru_hidden], Distribution::Uniform(-1.0, 1.0), &device);
        let mut hidden = hidden0.clone();
        let (mut means, mut vals) = (Vec::new(), Vec::new());
        for (t, x) in per_step.iter().enumerate() {
            let (mean, _, value, next) = net.forward_step(
                x.robot.clone(),
                x.entities.clone(),
                x.mask.clone(),
                x.pair_mask.clone(),
                hidden,
                resets.clone().narrow(0, t, 1).reshape([batch]),
            );
            means.push(mean);
            vals.push(value);
            hidden = next;
        }
        let stack2 = |f: &dyn Fn(&Inputs) -> Tensor<2>| Tensor::stack::<3>(per_step.iter().map(f).collect(), 0);
        let stack3 = |f: &dyn Fn(&Inputs) -> Tensor<3>| Tensor::stack::<4>(per_step.iter().map(f).collect(), 0);
        let mask = Tensor::stack::<3>(per_step.iter().map(|x| x.mask.clone()).collect(), 0);
        let pair_mask = Tensor::stack::<4>(per_step.iter().map(|x| x.pair_mask.clone()).collect(), 0);
        let (mean, log_std, value, last) = net.forward_sequence(
            stack2(&|x| x.robot.clone()),
            stack3(&|x| x.entities.clone()),
            mask,
            pair_mask,
            hidden0,
            resets,
        );
        assert_eq!(mean.dims(), [steps, batch, 2]);
        assert_eq!(value.dims(), [steps, batch]);
        assert_eq!(log_std.dims(), [2]);
        let diffs = [
            max_diff(mean, Tensor::stack::<3>(means, 0)),
            max_diff(value, Tensor::stack::<2>(vals, 0)),
            max_diff(last, hidden),
        ];
        // Observed on burn-flex: all exactly 0. Other backends may round differently.
        println!("forward_sequence vs forward_step, {steps} x {batch}: max differences {diffs:?}");
        assert!(diffs.iter().all(|&d| d < 1e-5), "max differences {diffs:?}");
    }

    /// Checks that every float parameter has a finite, non-zero gradient.
    struct AllGradients<'a> {
        grads: &'a Gradients,
        missing: Vec<String>,
        seen: usize,
    }

    impl ModuleVisitor for AllGradients<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.seen += 1;
            let shape = param.val().dims();
            match param.val().grad(self.grads) {
                None => self.missing.push(format!("{shape:?}: no gradient")),
                Some(grad) => {
                    let g = values(grad);
                    if !g.iter().all(|v| v.is_finite()) || g.iter().all(|&v| v == 0.0) {
                        self.missing.push(format!("{shape:?}: zero or non-finite gradient"));
                    }
                }
            }
        }
    }

    #[test]
    fn a_gradient_reaches_every_parameter() {
        let device = training_device();
        let config = PolicyConfig::compact();
        let net = PolicyNet::new(&config, &device);
        let (steps, batch) = (3, 4);
        let stack = |batchers: Vec<Inputs>| {
            let robot = Tensor::stack::<3>(batchers.iter().map(|x| x.robot.clone()).collect(), 0);
            let entities = Tensor::stack::<4>(batchers.iter().map(|x| x.entities.clone()).collect(), 0);
            let mask = Tensor::stack::<3>(batchers.iter().map(|x| x.mask.clone()).collect(), 0);
            let pair_mask = Tensor::stack::<4>(batchers.iter().map(|x| x.pair_mask.clone()).collect(), 0);
            (robot, entities, mask, pair_mask)
        };
        let (robot, entities, mask, pair_mask) = stack((0..steps).map(|_| inputs(&config, batch, &device)).collect());
        // A non-zero initial state, or the GRU's hidden weights get no gradient at step 0.
        let hidden = Tensor::random([batch, 128], Distribution::Uniform(-1.0, 1.0), &device);
        let reset = Tensor::zeros([steps, batch], &device);
        let (mean, log_std, value, last) = net.forward_sequence(robot, entities, mask, pair_mask, hidden, reset);
        let action = Tensor::<3>::random([steps, batch, 2], Distribution::Normal(0.0, 1.0), &device);
        let log_std3 = log_std.clone().unsqueeze_dim::<2>(0).unsqueeze_dim::<3>(0);
        let loss = ((action - mean) / log_std3.exp()).powi_scalar(2).mean()
            + log_std.sum()
            + value.powi_scalar(2).mean()
            + last.mean();
        let grads = loss.backward();
        let mut visitor = AllGradients { grads: &grads, missing: Vec::new(), seen: 0 };
        net.visit(&mut visitor);
        assert!(visitor.seen > 30, "visited {} parameters", visitor.seen);
        assert!(visitor.missing.is_empty(), "{:?}", visitor.missing);
    }

    #[test]
    fn validation_names_the_field() {
        assert!(PolicyConfig::crowdnav().validate().is_ok());
        assert!(PolicyConfig::compact().validate().is_ok());
        let field = |config: PolicyConfig| config.validate().expect_err("invalid").field;
        let bad = PolicyConfig { attention_heads: 7, ..PolicyConfig::compact() };
        assert_eq!(field(bad).as_deref(), Some("attention_heads"));
        let bad = PolicyConfig { gru_hidden: 0, ..PolicyConfig::compact() };
        assert_eq!(field(bad).as_deref(), Some("gru_hidden"));
        let bad = PolicyConfig { log_std_init: f64::NAN, ..PolicyConfig::compact() };
        assert_eq!(field(bad).as_deref(), Some("log_std_init"));
        for bound in [0.0, -1.0, f64::NAN, 1e3] {
            let bad = PolicyConfig { mean_bound: Some(bound), ..PolicyConfig::compact() };
            assert_eq!(field(bad).as_deref(), Some("mean_bound"), "{bound}");
        }
        let json = serde_json::json!({ "entity_hidden": 1, "extra": 2 });
        assert!(serde_json::from_value::<PolicyConfig>(json).is_err());
        let round: PolicyConfig =
            serde_json::from_value(serde_json::to_value(PolicyConfig::compact()).expect("serializes")).expect("parses");
        assert_eq!(round, PolicyConfig::compact());
        let bounded = PolicyConfig { mean_bound: Some(1.5), ..PolicyConfig::compact() };
        let round: PolicyConfig =
            serde_json::from_value(serde_json::to_value(&bounded).expect("serializes")).expect("parses");
        assert_eq!(round, bounded);
    }

    #[test]
    fn a_preset_with_changed_fields_keeps_the_rest_of_the_preset() {
        let parse = |json| serde_json::from_value::<PolicyConfig>(json);
        let offsets =
            parse(serde_json::json!({ "preset": "crowdnav", "entity_features": "offsets", "gru_hidden": 64 }));
        let expected =
            PolicyConfig { entity_features: EntityFeatures::Offsets, gru_hidden: 64, ..PolicyConfig::crowdnav() };
        assert_eq!(offsets.expect("parses"), expected);
        assert_eq!(parse(serde_json::json!({ "preset": "compact" })).expect("parses"), PolicyConfig::compact());
        let bounded = parse(serde_json::json!({ "preset": "compact", "mean_bound": 2.0 })).expect("parses");
        assert_eq!(bounded.mean_bound, Some(2.0));
        // `null` removes a bound whatever the preset's is; absent keeps the preset's.
        let changes = |json| serde_json::from_value::<PresetWith>(json).expect("parses").mean_bound;
        assert_eq!(changes(serde_json::json!({ "preset": "compact" })), None);
        assert_eq!(changes(serde_json::json!({ "preset": "compact", "mean_bound": null })), Some(None));
        assert_eq!(changes(serde_json::json!({ "preset": "compact", "mean_bound": 1.0 })), Some(Some(1.0)));
        for bad in [
            serde_json::json!({ "preset": "huge" }),
            serde_json::json!({ "preset": "compact", "width": 3 }),
            serde_json::json!({ "preset": 3 }),
        ] {
            assert!(parse(bad.clone()).is_err(), "{bad}");
        }
    }
}
