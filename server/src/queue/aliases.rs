//! Model aliases: names for trained predictors, so clients of the
//! prediction endpoint ask for `eth-full` rather than a run id that changes with every retrain.
//!
//! An alias names one succeeded `predict.train` run that holds its best checkpoint;
//! setting it again points it at another run. Names start with a letter and are
//! never all digits, so they cannot be mistaken for run ids.

use relnav_worker::predict::train::BEST_CHECKPOINT;
use serde::Serialize;
use sqlx::Row;
use sqlx::sqlite::SqliteRow;

use super::{Queue, QueueError, Result, RunStatus};
use crate::db::queries;
use crate::sweep::SpecError;
use crate::time::now_ms;

/// The kind of run an alias may name.
pub const SERVED_KIND: &str = "predict.train";
/// The longest alias.
pub const MAX_ALIAS_LEN: usize = 64;

/// An alias and the run it names.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct AliasView {
    /// The name.
    pub name: String,
    /// The `predict.train` run it names.
    pub run_id: i64,
    /// When it was first set, epoch milliseconds.
    pub created_at_ms: i64,
    /// When it was last pointed at a run, epoch milliseconds.
    pub updated_at_ms: i64,
}

impl AliasView {
    fn from_row(row: &SqliteRow) -> Self {
        Self {
            name: row.get("name"),
            run_id: row.get("run_id"),
            created_at_ms: row.get("created_at"),
            updated_at_ms: row.get("updated_at"),
        }
    }
}

/// Checks an alias: 1 to [`MAX_ALIAS_LEN`] ASCII letters, digits, `.`, `_` or `-`,
/// starting with a letter, and none of `reserved` (the built-in models' names).
pub fn check_alias(name: &str, reserved: &[&str]) -> Result<(), SpecError> {
    let bad = |why: &str| Err(SpecError::invalid("name", format!("alias `{name}`: {why}")));
    if name.is_empty() || MAX_ALIAS_LEN < name.len() {
        return bad(&format!("must have 1 to {MAX_ALIAS_LEN} characters"));
    }
    if !name.starts_with(|c: char| c.is_ascii_alphabetic()) {
        return bad("must start with a letter (run ids are numbers)");
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')) {
        return bad("may hold only letters, digits, '.', '_' and '-'");
    }
    if reserved.contains(&name) {
        return bad("is the name of a built-in model");
    }
    Ok(())
}

impl Queue {
    /// Points `name` at `run_id`, which must be a succeeded `predict.train` run
    /// holding its best checkpoint (404 if the run does not exist, 422 for another
    /// kind, 409 while it has not succeeded). The name is checked by the caller
    /// with [`check_alias`].
    pub async fn set_alias(&self, name: &str, run_id: i64) -> Result<AliasView> {
        let mut tx = self.db.write().await?;
        let target = sqlx::query(queries::ALIAS_TARGET)
            .bind(run_id)
            .bind(BEST_CHECKPOINT)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or_else(|| QueueError::NotFound(format!("run {run_id}")))?;
        let kind: String = target.get("kind");
        if kind != SERVED_KIND {
            let message = format!("run {run_id} is a {kind} run; an alias names a {SERVED_KIND} run");
            return Err(SpecError::invalid("run_id", message).into());
        }
        let status: String = target.get("status");
        if status != RunStatus::Succeeded.as_str() {
            return Err(QueueError::Conflict(format!("run {run_id} is {status}; an alias names a succeeded run")));
        }
        if !target.get::<bool, _>("has_artifact") {
            return Err(QueueError::Conflict(format!("run {run_id} has no {BEST_CHECKPOINT}")));
        }
        let row = sqlx::query(queries::UPSERT_ALIAS).bind(name).bind(run_id).bind(now_ms()).fetch_one(&mut *tx).await?;
        tx.commit().await?;
        Ok(AliasView::from_row(&row))
    }

    /// The alias `name`, if set.
    pub async fn alias(&self, name: &str) -> Result<Option<AliasView>> {
        let row = sqlx::query(queries::GET_ALIAS).bind(name).fetch_optional(self.db.pool()).await?;
        Ok(row.as_ref().map(AliasView::from_row))
    }

    /// Every alias, by name.
    pub async fn aliases(&self) -> Result<Vec<AliasView>> {
        let rows = sqlx::query(queries::LIST_ALIASES).fetch_all(self.db.pool()).await?;
        Ok(rows.iter().map(AliasView::from_row).collect())
    }

    /// Removes the alias `name` (404 if it is not set).
    pub async fn remove_alias(&self, name: &str) -> Result<()> {
        let mut tx = self.db.write().await?;
        let removed = sqlx::query(queries::DELETE_ALIAS).bind(name).execute(&mut *tx).await?.rows_affected();
        tx.commit().await?;
        match removed {
            0 => Err(QueueError::NotFound(format!("alias `{name}`"))),
            _ => Ok(()),
        }
    }
}
