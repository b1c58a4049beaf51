//! `relnav predict`: the reference client of the gRPC prediction endpoint.
//!
//! Reads `{ "histories": [[[x, y], ...], ...], "num_samples": K, "horizon": T_f }`,
//! prints the shape of the reply (`K x N x T_f`) and writes it whole as JSON with `--output`.

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::Context as _;
use relnav_proto::v1::predictor_client::PredictorClient;
use relnav_proto::v1::{AgentHistory, PredictReply, PredictRequest};
use relnav_server::auth::Auth;
use serde::Deserialize;
use serde_json::{Value, json};
use tonic::transport::Endpoint;

/// Options of `relnav predict`.
#[derive(clap::Args)]
pub struct PredictArgs {
    /// The coordinator's gRPC URL.
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    server: String,
    /// The model: an alias such as constant-velocity, or a predict.train run id.
    #[arg(long)]
    model: String,
    /// The request file.
    #[arg(long)]
    input: PathBuf,
    /// Where to write the full reply as JSON.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Seed of the sampling noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Bearer token.
    #[arg(long, env = "RELNAV_TOKEN", hide_env_values = true)]
    token: Option<String>,
}

/// The request file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputFile {
    histories: Vec<Vec<[f32; 2]>>,
    num_samples: u32,
    horizon: u32,
    #[serde(default)]
    agent_types: Vec<i32>,
}

/// Calls `Predict` and reports the reply.
pub async fn run(args: PredictArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let input: InputFile = serde_json::from_str(&text).with_context(|| format!("{}", args.input.display()))?;
    let auth = Auth::new(args.token).context("--token")?.client().context("--token")?;
    let channel = Endpoint::from_str(&args.server)
        .with_context(|| format!("--server: bad URL `{}`", args.server))?
        .connect()
        .await
        .with_context(|| format!("cannot reach {}", args.server))?;
    let mut client = PredictorClient::with_interceptor(channel, auth)
        .max_decoding_message_size(256 << 20)
        .max_encoding_message_size(64 << 20);
    let request = PredictRequest {
        model: args.model,
        agents: input
            .histories
            .iter()
            .map(|history| AgentHistory { xy: history.iter().flat_map(|point| *point).collect() })
            .collect(),
        agent_types: input.agent_types,
        num_samples: input.num_samples,
        horizon: input.horizon,
        seed: args.seed,
    };
    let reply =
        client.predict(request).await.map_err(|status| anyhow::anyhow!("{}: {}", status.code(), status.message()))?;
    let reply = reply.into_inner();
    println!(
        "{} x {} x {} samples from `{}`, {} relational steps",
        reply.num_samples,
        reply.num_agents,
        reply.horizon,
        reply.model,
        reply.relations.len()
    );
    if let Some(output) = args.output {
        let document = to_json(&reply);
        std::fs::write(&output, serde_json::to_vec_pretty(&document)?)
            .with_context(|| format!("writing {}", output.display()))?;
        println!("reply written to {}", output.display());
    }
    Ok(())
}

/// The reply with its flat arrays nested to their shapes.
fn to_json(reply: &PredictReply) -> Value {
    let (k, n, t) = (reply.num_samples as usize, reply.num_agents as usize, reply.horizon as usize);
    let at = |i: usize| widen(reply.samples[i]);
    let samples: Vec<Vec<Vec<[f64; 2]>>> = (0..k)
        .map(|s| {
            (0..n).map(|a| (0..t).map(|f| ((s * n + a) * t + f) * 2).map(|i| [at(i), at(i + 1)]).collect()).collect()
        })
        .collect();
    let relations: Vec<Value> = reply
        .relations
        .iter()
        .map(|step| {
            let edges = step.num_edge_types.max(1) as usize;
            let hyperedges = step.num_hyperedges.max(1) as usize;
            let types = step.num_hyperedge_types.max(1) as usize;
            let rows = |values: &[f32], width: usize| -> Vec<Vec<f64>> {
                values.chunks(width).map(|row| row.iter().copied().map(widen).collect()).collect()
            };
            let edge_rows = rows(&step.edge_type_probs, edges);
            json!({
                "step": step.step,
                "edge_type_probs": edge_rows.chunks(n.max(1)).collect::<Vec<_>>(),
                "incidence": rows(&step.incidence, hyperedges),
                "hyperedge_type_probs": rows(&step.hyperedge_type_probs, types),
            })
        })
        .collect();
    let hyperedges = reply.relations.first().map_or(1, |step| step.num_hyperedges.max(1) as usize);
    let membership: Vec<Vec<f64>> =
        reply.membership_probs.chunks(hyperedges).map(|row| row.iter().copied().map(widen).collect()).collect();
    json!({
        "model": reply.model,
        "shape": [k, n, t, 2],
        "samples": samples,
        "relations": relations,
        "membership_probs": membership,
    })
}

/// An `f32` as the `f64` with the same shortest decimal form (1.8f32 -> 1.8).
fn widen(value: f32) -> f64 {
    value.to_string().parse().unwrap_or(f64::NAN)
}
