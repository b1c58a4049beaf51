//! The coordinator's SQLite database: opening it in WAL mode, migrating it, and
//! starting the `BEGIN IMMEDIATE` transactions every write goes through.
//!
//! The coordinator is the only process that opens the file. SQL statements live
//! in `queries/*.sql`, one per file, loaded with `include_str!`.

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Sqlite, Transaction};

/// The statements of the queue, each from its own `.sql` file.
pub mod queries;

/// A handle to the coordinator's database (cheap to clone).
#[derive(Debug, Clone)]
pub struct Db {
    pool: SqlitePool,
}

/// A write transaction started with `BEGIN IMMEDIATE`, so it holds SQLite's write
/// lock from its first statement and never fails to upgrade half-way.
pub type WriteTx = Transaction<'static, Sqlite>;

impl Db {
    /// Opens (creating if needed) the database file at `path` and applies every
    /// migration under `migrations/`.
    pub async fn open(path: &Path) -> Result<Self, sqlx::Error> {
        let options = SqliteConnectOptions::from_str(&format!("sqlite://{}", path.display()))?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            // WAL with synchronous=NORMAL is durable across process crashes (kill -9);
            // only an OS crash can lose the last commits.
            .synchronous(SqliteSynchronous::Normal)
            .busy_timeout(Duration::from_secs(10))
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new().max_connections(4).min_connections(1).connect_with(options).await?;
        sqlx::migrate!("../migrations").run(&pool).await?;
        Ok(Self { pool })
    }

    /// The pool, for reads.
    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// Starts a write transaction.
    pub async fn write(&self) -> Result<WriteTx, sqlx::Error> {
        self.pool.begin_with("BEGIN IMMEDIATE").await
    }
}
