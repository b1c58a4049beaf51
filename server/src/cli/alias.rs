//! `relnav alias`: names for trained predictors, which the prediction endpoint serves.

use clap::{Args, Subcommand};
use relnav_server::terminal::printable;

use super::{ServerUrl, client};

#[derive(Args)]
pub struct AliasArgs {
    #[command(subcommand)]
    action: AliasAction,
}

#[derive(Subcommand)]
pub enum AliasAction {
    /// Points NAME at a succeeded predict.train run (creating or moving it).
    Set {
        /// The alias: a letter, then letters, digits, '.', '_' or '-'.
        name: String,
        /// The predict.train run.
        run_id: i64,
        #[command(flatten)]
        server: ServerUrl,
    },
    /// Lists every alias.
    List {
        #[command(flatten)]
        server: ServerUrl,
    },
    /// Removes an alias (the run and its checkpoint stay).
    Rm {
        /// The alias.
        name: String,
        #[command(flatten)]
        server: ServerUrl,
    },
}

pub async fn run(args: AliasArgs) -> anyhow::Result<()> {
    match args.action {
        AliasAction::Set { name, run_id, server } => {
            let alias = client(server)?.set_alias(&name, run_id).await?;
            println!("{} -> run {}", alias["name"].as_str().unwrap_or(&name), alias["run_id"]);
        }
        AliasAction::List { server } => {
            let aliases = client(server)?.aliases().await?;
            println!("{:<24} {:>6}", "alias", "run");
            for alias in aliases.as_array().into_iter().flatten() {
                println!("{:<24} {:>6}", printable(alias["name"].as_str().unwrap_or("")), alias["run_id"]);
            }
        }
        AliasAction::Rm { name, server } => {
            client(server)?.remove_alias(&name).await?;
            println!("removed {name}");
        }
    }
    Ok(())
}
