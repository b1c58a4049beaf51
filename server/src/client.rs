//! A small REST client for the coordinator, used by `relnav submit`, `status`,
//! `table`, `quickstart` and `slurm submit`.
//!
//! Error replies are turned back into their `{ error, field }` message.

use anyhow::{Context as _, bail};
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::auth::Auth;
use crate::http::ErrorBody;

/// A client for one coordinator's REST API.
#[derive(Debug, Clone)]
pub struct ApiClient {
    base: String,
    http: reqwest::Client,
    auth: Auth,
}

/// The query of a table request.
#[derive(Debug, Clone, Default)]
pub struct TableRequest {
    /// Comma-separated row paths.
    pub rows: Option<String>,
    /// A column path.
    pub cols: Option<String>,
    /// Comma-separated metric names.
    pub metric: String,
    /// md, csv, tex or json.
    pub format: Option<String>,
    /// Decimals.
    pub digits: Option<usize>,
}

impl ApiClient {
    /// A client for the coordinator at `base` (e.g. `http://127.0.0.1:8080`).
    pub fn new(base: &str, auth: Auth) -> Self {
        Self { base: base.trim_end_matches('/').to_owned(), http: reqwest::Client::new(), auth }
    }

    fn request(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let builder = self.http.request(method, format!("{}{path}", self.base));
        match self.auth.header_value() {
            Some(value) => builder.header(reqwest::header::AUTHORIZATION, value),
            None => builder,
        }
    }

    async fn send<T: DeserializeOwned>(&self, builder: reqwest::RequestBuilder) -> anyhow::Result<T> {
        let text = self.send_text(builder).await?;
        serde_json::from_str(&text).with_context(|| format!("unexpected reply: {text}"))
    }

    async fn send_text(&self, builder: reqwest::RequestBuilder) -> anyhow::Result<String> {
        let response =
            builder.send().await.with_context(|| format!("cannot reach the coordinator at {}", self.base))?;
        let status = response.status();
        let text = response.text().await.context("reading the reply")?;
        if status.is_success() {
            return Ok(text);
        }
        match serde_json::from_str::<ErrorBody>(&text) {
            Ok(ErrorBody { error, field: Some(field) }) => bail!("{status}: {field}: {error}"),
            Ok(ErrorBody { error, field: None }) => bail!("{status}: {error}"),
            Err(_) => bail!("{status}: {text}"),
        }
    }

    /// Submits one sweep given as JSON.
    pub async fn submit(&self, spec: &Value) -> anyhow::Result<Value> {
        self.send(self.request(reqwest::Method::POST, "/v1/sweeps").json(spec)).await
    }

    /// Submits a YAML file's sweeps (one or several documents) in one request: the
    /// coordinator stores all of them or none. One reply per sweep, in order.
    pub async fn submit_yaml(&self, text: &str) -> anyhow::Result<Vec<Value>> {
        let builder = self
            .request(reqwest::Method::POST, "/v1/sweeps")
            .header(reqwest::header::CONTENT_TYPE, "application/yaml")
            .body(text.to_owned());
        match self.send(builder).await? {
            Value::Array(replies) => Ok(replies),
            reply => Ok(vec![reply]),
        }
    }

    /// Imports a result bundle (`POST /v1/imports`).
    pub async fn import(&self, body: &crate::http::ImportBody) -> anyhow::Result<crate::queue::ImportReport> {
        self.send(self.request(reqwest::Method::POST, "/v1/imports").json(body)).await
    }

    /// Every run of sweep `id` as `GET /v1/runs` lists them, in id order (every page).
    pub async fn sweep_runs(&self, id: i64) -> anyhow::Result<Vec<Value>> {
        let mut runs = Vec::new();
        let mut after = 0i64;
        loop {
            let page = self
                .get_json(&format!("/v1/runs?sweep={id}&after={after}&limit=1000"))
                .await
                .with_context(|| format!("sweep {id}: listing its runs"))?;
            let listed = page["runs"].as_array().context("a run listing without runs")?;
            runs.extend(listed.iter().cloned());
            match (page["more"].as_bool(), page["cursor"].as_i64()) {
                (Some(true), Some(cursor)) if !listed.is_empty() => after = cursor,
                _ => return Ok(runs),
            }
        }
    }

    /// Every sweep with counts.
    pub async fn sweeps(&self) -> anyhow::Result<Value> {
        self.send(self.request(reqwest::Method::GET, "/v1/sweeps")).await
    }

    /// The ids of the sweeps `references` name, each an id or a sweep's name; the sweep
    /// listing is fetched once, and only where a name is given.
    pub async fn sweep_ids(&self, references: &[String]) -> anyhow::Result<Vec<i64>> {
        let mut listing = None;
        let mut ids = Vec::with_capacity(references.len());
        for reference in references {
            let id = match reference.parse::<i64>() {
                Ok(id) => id,
                Err(_) => match &listing {
                    Some(listing) => sweep_id_in(reference, listing)?,
                    None => sweep_id_in(reference, listing.insert(self.sweeps().await?))?,
                },
            };
            ids.push(id);
        }
        Ok(ids)
    }

    /// One sweep with counts.
    pub async fn sweep(&self, id: i64) -> anyhow::Result<Value> {
        self.send(self.request(reqwest::Method::GET, &format!("/v1/sweeps/{id}"))).await
    }

    /// A sweep's table, rendered by the server.
    pub async fn table(&self, id: i64, request: &TableRequest) -> anyhow::Result<String> {
        let mut query: Vec<(&str, String)> = vec![("metric", request.metric.clone())];
        query.extend(request.rows.clone().map(|rows| ("rows", rows)));
        query.extend(request.cols.clone().map(|cols| ("cols", cols)));
        query.extend(request.format.clone().map(|format| ("format", format)));
        query.extend(request.digits.map(|digits| ("digits", digits.to_string())));
        self.send_text(self.request(reqwest::Method::GET, &format!("/v1/sweeps/{id}/table")).query(&query)).await
    }

    /// Points the alias `name` at a succeeded `predict.train` run.
    pub async fn set_alias(&self, name: &str, run_id: i64) -> anyhow::Result<Value> {
        let path = format!("/v1/aliases/{}", encode_segment(name));
        self.send(self.request(reqwest::Method::PUT, &path).json(&serde_json::json!({ "run_id": run_id }))).await
    }

    /// Every alias.
    pub async fn aliases(&self) -> anyhow::Result<Value> {
        self.send(self.request(reqwest::Method::GET, "/v1/aliases")).await
    }

    /// Removes the alias `name`.
    pub async fn remove_alias(&self, name: &str) -> anyhow::Result<()> {
        let path = format!("/v1/aliases/{}", encode_segment(name));
        self.send_text(self.request(reqwest::Method::DELETE, &path)).await.map(drop)
    }

    /// The registered workers, only those of one Slurm job when given.
    pub async fn workers(&self, slurm_job: Option<&str>) -> anyhow::Result<Value> {
        let query: Vec<(&str, &str)> = slurm_job.map(|job| ("slurm_job", job)).into_iter().collect();
        self.send(self.request(reqwest::Method::GET, "/v1/workers").query(&query)).await
    }

    /// GETs a binary reply (an artifact's bytes).
    pub async fn get_bytes(&self, path: &str) -> anyhow::Result<Vec<u8>> {
        let response = self
            .request(reqwest::Method::GET, path)
            .send()
            .await
            .with_context(|| format!("cannot reach the coordinator at {}", self.base))?;
        let status = response.status();
        let bytes = response.bytes().await.context("reading the reply")?;
        match status.is_success() {
            true => Ok(bytes.to_vec()),
            false => bail!("{status}: {}", String::from_utf8_lossy(&bytes)),
        }
    }

    /// GETs any path under the API and returns the JSON reply.
    pub async fn get_json(&self, path: &str) -> anyhow::Result<Value> {
        self.send(self.request(reqwest::Method::GET, path)).await
    }
}

/// Splits a YAML file into its documents (sweeps), as JSON values.
pub fn sweep_documents(text: &str) -> anyhow::Result<Vec<Value>> {
    use serde::Deserialize as _;
    let mut documents = Vec::new();
    for (index, document) in serde_yaml_ng::Deserializer::from_str(text).enumerate() {
        let value = Value::deserialize(document).with_context(|| format!("document {}", index + 1))?;
        if !value.is_null() {
            documents.push(value);
        }
    }
    Ok(documents)
}

/// `text` as one URL path segment: every byte outside `A-Za-z0-9._-` percent-encoded.
fn encode_segment(text: &str) -> String {
    text.bytes()
        .map(|byte| match byte {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'.' | b'_' | b'-' => char::from(byte).to_string(),
            _ => format!("%{byte:02X}"),
        })
        .collect()
}

/// The id of the one sweep named `name` in `listing` (`GET /v1/sweeps`); an error names
/// the ids where several sweeps have that name, and says where to look where none has.
pub fn sweep_id_in(name: &str, listing: &Value) -> anyhow::Result<i64> {
    let ids: Vec<i64> = listing
        .as_array()
        .into_iter()
        .flatten()
        .filter(|sweep| sweep["name"].as_str() == Some(name))
        .filter_map(|sweep| sweep["id"].as_i64())
        .collect();
    match ids[..] {
        [id] => Ok(id),
        [] => bail!("no sweep is named `{name}` (`relnav status` lists them)"),
        _ => {
            let ids: Vec<String> = ids.iter().map(i64::to_string).collect();
            bail!("{} sweeps are named `{name}` (ids {}): give an id", ids.len(), ids.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn a_sweep_name_resolves_to_its_one_id() {
        let listing = json!([
            {"id": 1, "name": "fig7-synthetic"},
            {"id": 2, "name": "table6-orca"},
            {"id": 3, "name": "table6-orca"},
        ]);
        assert_eq!(sweep_id_in("fig7-synthetic", &listing).expect("one sweep"), 1);
        let several = sweep_id_in("table6-orca", &listing).expect_err("two sweeps").to_string();
        assert!(several.contains("ids 2, 3"), "{several}");
        let none = sweep_id_in("fig8", &listing).expect_err("no sweep").to_string();
        assert!(none.contains("no sweep is named `fig8`"), "{none}");
    }
}
