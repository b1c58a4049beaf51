//! Artifacts of leased runs: uploads checked against the lease, stored by content (one blob
//! per sha256), and read back by the run itself or by a run that depends on it.

use sha2::{Digest, Sha256};

use super::lease::lease_holder;
use super::{ArtifactBytes, Queue, QueueError, Result, is_artifact_name, read};
use crate::db::{WriteTx, queries};
use crate::sweep::SpecError;
use crate::time::now_ms;

impl Queue {
    /// Refuses an upload before its bytes arrive: `name` must be a valid artifact name and
    /// `token` must hold run `run_id`'s lease now (a read; [`Queue::put_artifact`] checks
    /// again in its write).
    pub async fn check_upload(&self, run_id: i64, token: &str, name: &str) -> Result<()> {
        check_artifact_name(name)?;
        sqlx::query(queries::LEASE_HOLDER)
            .bind(run_id)
            .bind(token)
            .fetch_optional(self.db.pool())
            .await?
            .map(|_| ())
            .ok_or(QueueError::StaleLease { run_id })
    }

    /// Stores an artifact of the leased run; returns its sha256.
    pub async fn put_artifact(&self, run_id: i64, token: &str, name: &str, bytes: &[u8]) -> Result<String> {
        check_artifact_name(name)?;
        let sha256 = hex::encode(Sha256::digest(bytes));
        let mut tx = self.db.write().await?;
        let attempt = lease_holder(&mut tx, run_id, token).await?.attempt;
        store_artifact(&mut tx, run_id, name, bytes, &sha256, attempt, now_ms()).await?;
        tx.commit().await?;
        Ok(sha256)
    }

    /// Reads an artifact of the leased run (stored by any attempt), or of `owner` when
    /// the leased run depends on it (its inputs).
    pub async fn get_leased_artifact(
        &self,
        run_id: i64,
        token: &str,
        owner: i64,
        name: &str,
    ) -> Result<Option<ArtifactBytes>> {
        let mut tx = self.db.pool().begin().await?;
        may_read(&mut tx, run_id, token, owner).await?;
        let artifact = read::artifact(&mut *tx, owner, name).await?;
        tx.commit().await?;
        Ok(artifact)
    }

    /// The sha256 of the artifact [`get_leased_artifact`](Self::get_leased_artifact)
    /// would read, without reading its bytes (a worker's cache is by content).
    pub async fn leased_artifact_sha256(
        &self,
        run_id: i64,
        token: &str,
        owner: i64,
        name: &str,
    ) -> Result<Option<String>> {
        let mut tx = self.db.pool().begin().await?;
        may_read(&mut tx, run_id, token, owner).await?;
        let sha256 = sqlx::query_scalar(queries::ARTIFACT_SHA).bind(owner).bind(name).fetch_optional(&mut *tx).await?;
        tx.commit().await?;
        Ok(sha256)
    }
}

/// Stores artifact `name` of run `run_id` inside `tx` (replacing one of that name, whose
/// blob is dropped when nothing else points at it).
pub(super) async fn store_artifact(
    tx: &mut WriteTx,
    run_id: i64,
    name: &str,
    bytes: &[u8],
    sha256: &str,
    attempt: u32,
    at: i64,
) -> Result<()> {
    let replaced: Option<String> =
        sqlx::query_scalar(queries::ARTIFACT_SHA).bind(run_id).bind(name).fetch_optional(&mut **tx).await?;
    sqlx::query(queries::INSERT_BLOB).bind(sha256).bind(bytes.len() as i64).bind(bytes).execute(&mut **tx).await?;
    sqlx::query(queries::UPSERT_ARTIFACT)
        .bind(run_id)
        .bind(name)
        .bind(sha256)
        .bind(bytes.len() as i64)
        .bind(i64::from(attempt))
        .bind(at)
        .execute(&mut **tx)
        .await?;
    if let Some(replaced) = replaced.filter(|replaced| replaced != sha256) {
        sqlx::query(queries::DELETE_ORPHAN_BLOB).bind(replaced).execute(&mut **tx).await?;
    }
    Ok(())
}

fn check_artifact_name(name: &str) -> Result<()> {
    match is_artifact_name(name) {
        true => Ok(()),
        false => Err(QueueError::Invalid(SpecError {
            field: Some("name".into()),
            message: format!(
                "artifact name `{name}` must be 1-200 characters of [A-Za-z0-9._-], not starting with '.'"
            ),
            malformed: false,
        })),
    }
}

/// Whether the holder of `run_id`'s lease `token` may read `owner`'s artifacts: its own,
/// or those of a run it depends on.
async fn may_read(tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>, run_id: i64, token: &str, owner: i64) -> Result<()> {
    let holder = sqlx::query(queries::LEASE_HOLDER).bind(run_id).bind(token).fetch_optional(&mut **tx).await?;
    if holder.is_none() {
        return Err(QueueError::StaleLease { run_id });
    }
    if owner != run_id {
        let dependency: Option<i64> =
            sqlx::query_scalar(queries::IS_DEPENDENCY).bind(run_id).bind(owner).fetch_optional(&mut **tx).await?;
        if dependency.is_none() {
            return Err(QueueError::Forbidden(format!("run {run_id} does not depend on run {owner}")));
        }
    }
    Ok(())
}
