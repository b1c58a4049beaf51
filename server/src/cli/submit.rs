//! `relnav submit`: the sweeps of a YAML file, one per document, sent to a coordinator.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;

use super::{ServerUrl, client};

#[derive(Args)]
pub struct SubmitArgs {
    /// A YAML (or JSON) file of sweeps, one per document.
    file: PathBuf,
    #[command(flatten)]
    server: ServerUrl,
}

pub async fn run(args: SubmitArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let client = client(args.server)?;
    let replies = client.submit_yaml(&text).await.with_context(|| format!("{}", args.file.display()))?;
    for reply in replies {
        println!("{}", serde_json::to_string(&reply)?);
    }
    Ok(())
}
