//! The REST API's one error type: each variant is one status code, and every
//! error reaches the client as JSON `{ "error": ..., "field": ... }`.
//!
//! Database errors become 500s whose detail is logged, not shown. Messages and
//! fields quote at most a bounded prefix of what the client sent ([`crate::quote`]).

use axum::Json;
use axum::extract::rejection::{BytesRejection, PathRejection, QueryRejection};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::queue::QueueError;
use crate::sweep::SpecError;
use crate::table::TableError;

/// The JSON body of every error reply.
#[derive(Debug, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct ErrorBody {
    /// What went wrong.
    pub error: String,
    /// The dotted field or parameter at fault, when one is.
    pub field: Option<String>,
}

/// A REST failure.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// 400: the body or a parameter could not be read.
    #[error("{message}")]
    BadRequest {
        /// What is wrong.
        message: String,
        /// The field, if known.
        field: Option<String>,
    },
    /// 401: no token or the wrong one.
    #[error("{0}")]
    Unauthorized(String),
    /// 404: no such sweep, run, artifact or route.
    #[error("{0}")]
    NotFound(String),
    /// 409: the request does not fit the current state.
    #[error("{0}")]
    Conflict(String),
    /// 413: the body is over the limit.
    #[error("{0}")]
    TooLarge(String),
    /// 422: well-formed but invalid (schema, ranges, caps).
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
        /// The field, if known.
        field: Option<String>,
    },
    /// 500: the database or the server failed; details are logged.
    #[error("internal error")]
    Internal(#[source] anyhow::Error),
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = match &self {
            Self::BadRequest { .. } => StatusCode::BAD_REQUEST,
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::Conflict(_) => StatusCode::CONFLICT,
            Self::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::Invalid { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            Self::Internal(err) => {
                tracing::error!("internal error: {err:#}");
                StatusCode::INTERNAL_SERVER_ERROR
            }
        };
        let field = match &self {
            Self::BadRequest { field, .. } | Self::Invalid { field, .. } => field.clone(),
            _ => None,
        };
        let error = crate::quote::bound_quotes(&self.to_string()).into_owned();
        let field = field.map(|field| crate::quote::prefix(&field, crate::quote::QUOTED_BYTES * 2).into_owned());
        (status, Json(ErrorBody { error, field })).into_response()
    }
}

impl From<QueueError> for ApiError {
    fn from(err: QueueError) -> Self {
        match err {
            QueueError::NotFound(what) => Self::NotFound(format!("{what} not found")),
            QueueError::Invalid(spec) => spec.into(),
            QueueError::Conflict(message) => Self::Conflict(message),
            // Only the worker protocol raises these (another run's artifact that is no
            // input; a registration past max_workers).
            QueueError::Forbidden(message) | QueueError::Exhausted(message) => Self::Conflict(message),
            QueueError::StaleLease { .. } => Self::Conflict(err.to_string()),
            QueueError::Db(db) => Self::Internal(db.into()),
        }
    }
}

impl From<SpecError> for ApiError {
    fn from(err: SpecError) -> Self {
        match err.malformed {
            true => Self::BadRequest { message: err.message, field: err.field },
            false => Self::Invalid { message: err.message, field: err.field },
        }
    }
}

impl From<TableError> for ApiError {
    fn from(err: TableError) -> Self {
        Self::BadRequest { message: err.message, field: Some(err.field.to_owned()) }
    }
}

impl From<QueryRejection> for ApiError {
    fn from(rejection: QueryRejection) -> Self {
        let message = rejection.body_text();
        let field = message
            .split("unknown field `")
            .nth(1)
            .or_else(|| message.split(": ").nth(1))
            .and_then(|rest| rest.split(['`', ':']).next())
            .map(str::to_owned);
        Self::BadRequest { message, field }
    }
}

impl From<PathRejection> for ApiError {
    fn from(rejection: PathRejection) -> Self {
        Self::BadRequest { message: rejection.body_text(), field: Some("id".into()) }
    }
}

impl From<BytesRejection> for ApiError {
    fn from(rejection: BytesRejection) -> Self {
        match rejection.status() {
            StatusCode::PAYLOAD_TOO_LARGE => Self::TooLarge(rejection.body_text()),
            _ => Self::BadRequest { message: rejection.body_text(), field: None },
        }
    }
}
