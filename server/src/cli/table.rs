//! `relnav table`: sweeps' result tables from a coordinator or from result bundles.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use relnav_server::bundle;
use relnav_server::client::{ApiClient, TableRequest};
use relnav_server::table::{Table, TableFormat};

use super::{ServerUrl, client, print_report, registry};

#[derive(Args)]
pub struct TableArgs {
    /// The sweep's id or name; several stack their tables under a leading `sweep` label
    /// (Table VI: `experiments/table6-navigation.yaml` has a sweep per row). A result
    /// bundle's folder reads that bundle instead of a coordinator: alone, all its sweeps;
    /// with names, those of its sweeps.
    #[arg(required = true)]
    sweeps: Vec<String>,
    /// Comma-separated config paths labelling the rows; `seed` labels them by the runs'
    /// seeds (e.g. `--rows seed`: one row per seed).
    #[arg(long)]
    rows: Option<String>,
    /// A config path (or `seed`) whose values become columns.
    #[arg(long)]
    cols: Option<String>,
    /// Comma-separated metric names.
    #[arg(long)]
    metric: String,
    /// md, csv, tex or json.
    #[arg(long, default_value = "md")]
    format: String,
    /// Decimals shown.
    #[arg(long, default_value_t = 3)]
    digits: usize,
    /// Reads bundles with the test job kinds too (for tests).
    #[arg(long, hide = true)]
    test_kinds: bool,
    #[command(flatten)]
    server: ServerUrl,
}

pub async fn run(args: TableArgs) -> anyhow::Result<()> {
    let (bundles, names): (Vec<String>, Vec<String>) =
        args.sweeps.iter().cloned().partition(|arg| bundle::local::is_bundle(std::path::Path::new(arg)));
    if bundles.is_empty() {
        let client = client(args.server.clone())?;
        let sweeps = client.sweep_ids(&names).await?;
        return print_table(&client, &sweeps, &args).await;
    }
    let dirs: Vec<PathBuf> = bundles.iter().map(PathBuf::from).collect();
    let local = bundle::local::LocalBundles::open(&dirs, registry(args.test_kinds)).await?;
    let sweeps = match names.is_empty() {
        true => local.sweeps(),
        false => local.client.sweep_ids(&names).await?,
    };
    let printed = print_table(&local.client, &sweeps, &args).await;
    local.close().await?;
    printed
}

/// Prints the table of `sweeps`, stacked under their names when there are several.
async fn print_table(client: &ApiClient, sweeps: &[i64], args: &TableArgs) -> anyhow::Result<()> {
    let request = TableRequest {
        rows: args.rows.clone(),
        cols: args.cols.clone(),
        metric: args.metric.clone(),
        format: Some(args.format.clone()),
        digits: Some(args.digits),
    };
    if let [sweep] = sweeps[..] {
        return print_report(&client.table(sweep, &request).await?);
    }
    let format: TableFormat = serde_json::from_value(serde_json::Value::String(args.format.clone()))
        .map_err(|_| anyhow::anyhow!("--format: `{}` is not md, csv, tex or json", args.format))?;
    let request = TableRequest { format: Some("json".into()), ..request };
    let mut parts = Vec::with_capacity(sweeps.len());
    for sweep in sweeps {
        let table: Table = serde_json::from_str(&client.table(*sweep, &request).await?)
            .with_context(|| format!("sweep {sweep}: reading its table"))?;
        let name =
            client.get_json(&format!("/v1/sweeps/{sweep}")).await?["name"].as_str().unwrap_or_default().to_owned();
        parts.push((name, table));
    }
    let stacked = Table::stack(parts).context("stacking the sweeps' tables")?;
    print_report(&stacked.render(format, args.digits))
}
