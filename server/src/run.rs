//! What a run is, apart from where it is stored: its lifecycle, its attempts, its
//! deduplication hash and the names its artifacts may have; read by the queue, bundles
//! and tables alike.
//!
//! Lifecycle, as stored in `runs.status`:
//! queued -> leased -> succeeded | queued (retry) | failed | dead | cancelled.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Where a run is in its lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Waiting for a worker (possibly until its backoff ends).
    Queued,
    /// Held by a worker's lease.
    Leased,
    /// Finished with a result.
    Succeeded,
    /// Ended by an error a retry cannot fix, or by a dependency that ended badly.
    Failed,
    /// Failed on every allowed attempt.
    Dead,
    /// Stopped on request.
    Cancelled,
}

impl RunStatus {
    /// Every status, in lifecycle order.
    pub const ALL: [RunStatus; 6] =
        [Self::Queued, Self::Leased, Self::Succeeded, Self::Failed, Self::Dead, Self::Cancelled];

    /// The stored spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Leased => "leased",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Dead => "dead",
            Self::Cancelled => "cancelled",
        }
    }

    /// Whether the run will change no more without a retry.
    pub fn is_terminal(self) -> bool {
        !matches!(self, Self::Queued | Self::Leased)
    }
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A status spelled wrongly.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown run status `{0}`; expected one of queued, leased, succeeded, failed, dead, cancelled")]
pub struct UnknownStatus(pub String);

impl FromStr for RunStatus {
    type Err = UnknownStatus;

    fn from_str(text: &str) -> Result<Self, UnknownStatus> {
        Self::ALL.into_iter().find(|status| status.as_str() == text).ok_or_else(|| UnknownStatus(text.to_owned()))
    }
}

/// One attempt of a run (as a bundle carries it, too).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AttemptView {
    /// Attempt number.
    pub number: u32,
    /// The worker that ran it.
    pub worker_id: String,
    /// Where that worker ran (its host, or `slurm-JOB_TASK@host`).
    pub worker_name: Option<String>,
    /// The worker's git commit.
    pub code_version: String,
    /// running, succeeded, failed, lost, cancelled or released.
    pub outcome: String,
    /// Its error, if any.
    pub error: Option<String>,
    /// When it was leased (epoch ms).
    pub started_at: i64,
    /// When it ended (epoch ms).
    pub ended_at: Option<i64>,
}

/// The deduplication hash of a run's kind, the kind's revision and canonical config.
/// Revision 1 hashes as before revisions existed, so stored runs of unrevised kinds
/// are still found.
pub fn config_hash(kind: &str, revision: u32, canonical_text: &str) -> String {
    let mut hasher = Sha256::new();
    hasher.update(kind.as_bytes());
    if revision > 1 {
        hasher.update(format!("@{revision}").as_bytes());
    }
    hasher.update(b"\n");
    hasher.update(canonical_text.as_bytes());
    hex::encode(hasher.finalize())
}

/// Whether `name` is an artifact name: 1-200 characters of `[A-Za-z0-9._-]`, not
/// starting with `.`, so it is also a plain file name (bundles store artifacts by it).
pub fn is_artifact_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && name.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-'))
        && !name.starts_with('.')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kinds_revision_is_part_of_the_dedup_hash_and_revision_1_hashes_as_before() {
        let text = r#"{"steps":3}"#;
        // The hash every run stored before revisions existed.
        let before = hex::encode(Sha256::digest(format!("test.sleep\n{text}").as_bytes()));
        assert_eq!(config_hash("test.sleep", 1, text), before);
        assert_ne!(config_hash("test.sleep", 2, text), before);
        assert_ne!(config_hash("test.sleep", 2, text), config_hash("test.sleep", 3, text));
    }
}
