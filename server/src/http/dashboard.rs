//! The browser dashboard: its page at `/` and its scripts and styles under `/ui/`,
//! compiled into the binary (`server/dashboard/`), so installing relnav installs it.
//!
//! These routes carry no data and sit outside the token check: the page asks for the
//! token and sends it with every `/v1` call. A strict Content-Security-Policy allows
//! scripts from this origin only (the inline import map by its hash), so nothing a run
//! stored can ever run as code in the page, even if it reached the DOM as markup.

use std::sync::OnceLock;

use axum::extract::{Path, State};
use axum::http::header::{CACHE_CONTROL, CONTENT_SECURITY_POLICY, CONTENT_TYPE, X_CONTENT_TYPE_OPTIONS};
use axum::http::{HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use base64::Engine;
use sha2::{Digest, Sha256};

use super::{ApiError, AppState};

/// One compiled-in file of the dashboard.
struct Asset {
    path: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

macro_rules! asset {
    ($path:literal, $content_type:expr) => {
        Asset { path: $path, content_type: $content_type, bytes: include_bytes!(concat!("../../dashboard/", $path)) }
    };
}

const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";

/// Everything under `/ui/`.
const ASSETS: &[Asset] = &[
    asset!("app.js", JS),
    asset!("api.js", JS),
    asset!("poll.js", JS),
    asset!("ui.js", JS),
    asset!("pages/actions.js", JS),
    asset!("pages/charts.js", JS),
    asset!("pages/models.js", JS),
    asset!("pages/results.js", JS),
    asset!("pages/run.js", JS),
    asset!("pages/submit.js", JS),
    asset!("pages/sweep.js", JS),
    asset!("pages/sweeps.js", JS),
    asset!("pages/workers.js", JS),
    asset!("style.css", CSS),
    asset!("vendor/preact.mjs", JS),
    asset!("vendor/hooks.mjs", JS),
    asset!("vendor/htm.mjs", JS),
    asset!("vendor/uPlot.iife.min.js", JS),
    asset!("vendor/uPlot.min.css", CSS),
];

const INDEX: &str = include_str!("../../dashboard/index.html");
const IMPORT_MAP: &str = include_str!("../../dashboard/importmap.json");

/// The page and the policy naming its one inline script (the import map) by hash.
struct Index {
    html: String,
    policy: HeaderValue,
}

fn index() -> &'static Index {
    static INDEX_PAGE: OnceLock<Index> = OnceLock::new();
    INDEX_PAGE.get_or_init(|| {
        let import_map = IMPORT_MAP.trim();
        let hash = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(import_map.as_bytes()));
        let policy = format!(
            "default-src 'none'; script-src 'self' 'sha256-{hash}'; style-src 'self'; img-src 'self' blob: data:; \
             connect-src 'self'; font-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
        );
        Index {
            html: INDEX.replace("IMPORTMAP", import_map),
            policy: HeaderValue::from_str(&policy).expect("the policy is ASCII"),
        }
    })
}

/// The dashboard's routes: `/`, `/ui/session.json` and `/ui/{*path}`.
pub fn routes() -> Router<AppState> {
    Router::new().route("/", get(page)).route("/ui/session.json", get(session)).route("/ui/{*path}", get(file))
}

/// What the page needs before its first call: whether to ask for a token (so a tab
/// without one shows the prompt instead of provoking a 401).
#[derive(Debug, serde::Serialize)]
struct Session {
    token_required: bool,
}

async fn session(State(state): State<AppState>) -> Json<Session> {
    Json(Session { token_required: state.auth.is_enabled() })
}

async fn page() -> Response {
    let index = index();
    let headers = [
        (CONTENT_TYPE, HeaderValue::from_static("text/html; charset=utf-8")),
        (CONTENT_SECURITY_POLICY, index.policy.clone()),
        (CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        (X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
    ];
    (StatusCode::OK, headers, index.html.as_str()).into_response()
}

async fn file(Path(path): Path<String>) -> Result<Response, ApiError> {
    let asset = ASSETS.iter().find(|asset| asset.path == path).ok_or_else(|| {
        ApiError::NotFound(format!("no dashboard file `{}`", crate::quote::prefix(&path, crate::quote::QUOTED_BYTES)))
    })?;
    let headers = [
        (CONTENT_TYPE, HeaderValue::from_static(asset.content_type)),
        (CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        (X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
    ];
    Ok((StatusCode::OK, headers, asset.bytes).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file the scripts import or the page links is compiled in, and nothing else
    /// under `server/dashboard/` is left out.
    #[test]
    fn every_dashboard_file_is_served() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("dashboard");
        let mut on_disk = Vec::new();
        let mut stack = vec![root.clone()];
        while let Some(dir) = stack.pop() {
            for entry in std::fs::read_dir(&dir).expect("the dashboard folder") {
                let path = entry.expect("an entry").path();
                if path.is_dir() {
                    stack.push(path);
                } else if matches!(path.extension().and_then(|e| e.to_str()), Some("js" | "mjs" | "css")) {
                    on_disk.push(path.strip_prefix(&root).expect("under root").to_string_lossy().replace('\\', "/"));
                }
            }
        }
        on_disk.sort();
        let mut served: Vec<String> = ASSETS.iter().map(|asset| asset.path.to_owned()).collect();
        served.sort();
        assert_eq!(on_disk, served);
        for asset in ASSETS {
            let expected = if asset.path.ends_with(".css") { CSS } else { JS };
            assert_eq!(asset.content_type, expected, "{}", asset.path);
        }
    }

    /// The page's import map is the one the policy's hash allows, and every module it
    /// maps is served.
    #[test]
    fn the_import_map_is_inlined_under_its_hash() {
        let index = index();
        let import_map: serde_json::Value = serde_json::from_str(IMPORT_MAP).expect("the import map is JSON");
        assert!(index.html.contains(IMPORT_MAP.trim()));
        assert!(!index.html.contains("IMPORTMAP"));
        let hash = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(IMPORT_MAP.trim().as_bytes()));
        assert!(index.policy.to_str().expect("ASCII").contains(&format!("'sha256-{hash}'")));
        for target in import_map["imports"].as_object().expect("imports").values() {
            let path = target.as_str().expect("a path").strip_prefix("/ui/").expect("under /ui/");
            assert!(ASSETS.iter().any(|asset| asset.path == path), "{path} is not served");
        }
    }
}
