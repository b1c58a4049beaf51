//! Submission-time checks of the other runs' artifacts a config reads (the worker's
//! `job::inputs`): aliases resolved to run ids, kinds and states checked, dependencies added.
//!
//! A named run must exist, be of a kind the field accepts, and not have ended without
//! success (failed, dead, cancelled); a succeeded one must hold the artifact. A queued or
//! leased one is accepted (a sweep may read runs of a sweep it depends on): the reading
//! run waits for it, and fails if it ends without success.

use std::path::{Component, Path};

use relnav_worker::job::{ArtifactRef, Prepared, canonical_text};
use serde_json::json;

use super::{QueueError, Result, WriteTx};
use crate::db::queries;
use crate::quote;
use crate::sweep::{SpecError, SweepSpec, get_path_mut};

/// Resolves `prepared`'s inputs in place (aliases become run ids in its canonical config)
/// and returns the runs it must depend on.
pub(super) async fn resolve(tx: &mut WriteTx, spec: &SweepSpec, prepared: &mut Prepared) -> Result<Vec<i64>> {
    for named in &prepared.paths {
        check_file_reference(&locate(spec, &named.field), &named.path)?;
    }
    let mut depends_on = Vec::new();
    let mut rewritten = false;
    for input in &mut prepared.inputs {
        let field = locate(spec, &input.field);
        let (run, artifact) = match &input.reference {
            ArtifactRef::File(path) => {
                check_file_reference(&field, path)?;
                continue;
            }
            ArtifactRef::Run { run, artifact } => (*run, artifact.clone()),
            ArtifactRef::Alias { alias, artifact } => {
                let run: Option<i64> =
                    sqlx::query_scalar(queries::ALIAS_RUN).bind(alias).fetch_optional(&mut **tx).await?;
                let run = run.ok_or_else(|| {
                    invalid(&field, format!("alias `{}` not found", quote::prefix(alias, quote::QUOTED_BYTES)))
                })?;
                (run, artifact.clone())
            }
        };
        check_run(tx, &field, run, &artifact, input.kinds).await?;
        if matches!(input.reference, ArtifactRef::Alias { .. }) {
            // The kind's canonical config holds every field its inputs name.
            if let Some(slot) = get_path_mut(&mut prepared.canonical, &input.field) {
                *slot = json!({ "run": run, "artifact": artifact });
            }
            input.reference = ArtifactRef::Run { run, artifact };
            rewritten = true;
        }
        depends_on.push(run);
    }
    if rewritten {
        prepared.canonical_text = canonical_text(&prepared.canonical);
    }
    Ok(depends_on)
}

/// The named run exists, is of an accepted kind, has not ended without success, and
/// holds the artifact if it succeeded.
async fn check_run(tx: &mut WriteTx, field: &str, run: i64, artifact: &str, kinds: &[&str]) -> Result<()> {
    let row: Option<(String, String, bool)> =
        sqlx::query_as(queries::ALIAS_TARGET).bind(run).bind(artifact).fetch_optional(&mut **tx).await?;
    let (kind, status, has_artifact) = row.ok_or_else(|| invalid(field, format!("run {run} not found")))?;
    if !kinds.contains(&kind.as_str()) {
        return Err(invalid(field, format!("run {run} is a {kind} run; this field reads {}", kinds.join(" or "))));
    }
    match status.as_str() {
        "failed" | "dead" | "cancelled" => Err(invalid(field, format!("run {run} is {status}; it will never succeed"))),
        "succeeded" if !has_artifact => {
            Err(invalid(field, format!("run {run} has no artifact `{}`", quote::prefix(artifact, quote::QUOTED_BYTES))))
        }
        _ => Ok(()),
    }
}

/// A file or folder a sweep names is opened by a worker on its own host: from the API only
/// a path relative to the worker's data (or cache) directory that does not climb out of
/// it is accepted.
fn check_file_reference(field: &str, path: &Path) -> Result<()> {
    let inside = path.components().all(|part| matches!(part, Component::Normal(_) | Component::CurDir));
    match inside {
        true => Ok(()),
        false => Err(invalid(
            field,
            format!(
                "`{}`: a file a sweep names must be relative to the worker's data directory, without `..`",
                quote::prefix(&path.display().to_string(), quote::QUOTED_BYTES)
            ),
        )),
    }
}

/// `base.FIELD`, or `grid.FIELD` when the grid sets it.
fn locate(spec: &SweepSpec, field: &str) -> String {
    let from_grid = spec.grid.keys().any(|path| path == field || field.starts_with(&format!("{path}.")));
    format!("{}.{field}", if from_grid { "grid" } else { "base" })
}

fn invalid(field: &str, message: String) -> QueueError {
    QueueError::Invalid(SpecError { field: Some(field.to_owned()), message, malformed: false })
}
