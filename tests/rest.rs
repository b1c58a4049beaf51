//! The REST API through `app()` without a socket: sweeps in YAML and JSON, every
//! bad input a 4xx JSON error naming the problem with nothing stored, tables in
//! every format, the OpenAPI document and bearer-token auth.

mod support;

use std::collections::BTreeSet;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use http_body_util::BodyExt;
use relnav_server::auth::Auth;
use relnav_server::http::{AppState, app};
use relnav_server::queue::{Offer, Queue, RunFilter, WorkerInfo};
use relnav_worker::job::JobOutput;
use relnav_worker::predict::config::Preset;
use serde_json::{Value, json};
use tower::ServiceExt;

async fn router(token: Option<&str>) -> (Router, Queue, tempfile::TempDir) {
    router_with_body_limit(token, 64 << 10).await
}

async fn router_with_body_limit(token: Option<&str>, max_body_bytes: usize) -> (Router, Queue, tempfile::TempDir) {
    let (queue, dir) = support::queue().await;
    let state = AppState::new(queue.clone(), Auth::new(token.map(str::to_owned)).unwrap());
    (app(state, max_body_bytes), queue, dir)
}

async fn call(router: &Router, request: Request<Body>) -> (StatusCode, String) {
    let response = router.clone().oneshot(request).await.unwrap();
    let status = response.status();
    let bytes = response.into_body().collect().await.unwrap().to_bytes();
    (status, String::from_utf8_lossy(&bytes).into_owned())
}

fn post(uri: &str, content_type: &str, body: impl Into<Body>) -> Request<Body> {
    Request::post(uri).header(header::CONTENT_TYPE, content_type).body(body.into()).unwrap()
}

fn get(uri: &str) -> Request<Body> {
    Request::get(uri).body(Body::empty()).unwrap()
}

/// Posts a bad sweep and checks the status, the named field and that no sweep was stored.
async fn check_refused(
    router: &Router,
    body: &str,
    content_type: &str,
    status: StatusCode,
    field: Option<&str>,
    needle: &str,
) {
    let (got, text) = call(router, post("/v1/sweeps", content_type, body.to_owned())).await;
    assert_eq!(got, status, "{body} -> {text}");
    let error: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
    assert_eq!(error["field"].as_str(), field, "{text}");
    assert!(error["error"].as_str().unwrap().contains(needle), "{text}");
    let (_, sweeps) = call(router, get("/v1/sweeps")).await;
    assert_eq!(sweeps, "[]", "a refused sweep stores nothing");
}

#[tokio::test]
async fn bad_sweeps_are_refused_with_the_field_named_and_nothing_stored() {
    let (router, _, _dir) = router(None).await;
    let yaml = "application/yaml";
    let cases: &[(&str, &str, StatusCode, Option<&str>, &str)] = &[
        ("name: a\nkind: test.sleep\ngrid: {value: [1, 2", yaml, StatusCode::BAD_REQUEST, None, "malformed YAML"),
        ("{\"name\": \"a\", ", "application/json", StatusCode::BAD_REQUEST, None, "malformed JSON"),
        (
            "name: a\nkind: test.sleep\nbase: { sleep_ms: 1, colour: red }",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("base.colour"),
            "unknown field `colour`",
        ),
        (
            "name: a\nkind: test.sleep\nseed: [1]",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("seed"),
            "unknown field `seed`",
        ),
        (
            "name: a\nkind: test.sleep\ngrid: { sleep_ms: [10, soon] }",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("grid.sleep_ms"),
            "invalid type",
        ),
        (
            "name: a\nkind: test.sleep\nmax_attempts: lots",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("max_attempts"),
            "invalid type",
        ),
        (
            "name: a\nkind: test.sleep\ngrid: { value: [] }",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("grid.value"),
            "lists no values",
        ),
        (
            "name: a\nkind: test.sleep\ngrid: { value: [1,2,3,4,5,6,7,8,9,10,11] }\nseeds: [1,2,3,4,5,6,7,8,9,10]",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("grid"),
            "over the cap of 100",
        ),
        ("name: a\nkind: predict.nonsense", yaml, StatusCode::UNPROCESSABLE_ENTITY, Some("kind"), "unknown job kind"),
        ("kind: test.sleep", yaml, StatusCode::UNPROCESSABLE_ENTITY, Some("name"), "missing field `name`"),
        // The second grid point is invalid: the first must not be stored either.
        (
            "name: a\nkind: test.sleep\ngrid: { steps: [1, 0] }",
            yaml,
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("grid.steps"),
            "at least 1",
        ),
    ];
    for &(body, content_type, status, field, needle) in cases {
        check_refused(&router, body, content_type, status, field, needle).await;
    }
    let oversized = format!("name: a\nkind: test.sleep\nbase: {{ value: 1 }}\n#{}", "x".repeat(70 << 10));
    let (status, text) = call(&router, post("/v1/sweeps", yaml, oversized)).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{text}");
    assert!(serde_json::from_str::<Value>(&text).is_ok(), "{text}");
}

#[tokio::test]
async fn unknown_ids_and_bad_parameters_are_4xx_json() {
    let (router, _, _dir) = router(None).await;
    for (uri, status, needle) in [
        ("/v1/runs/77", StatusCode::NOT_FOUND, "run 77 not found"),
        ("/v1/runs/77/metrics", StatusCode::NOT_FOUND, "run 77 not found"),
        ("/v1/runs/77/artifacts/x.bin", StatusCode::NOT_FOUND, "run 77 not found"),
        ("/v1/sweeps/5", StatusCode::NOT_FOUND, "sweep 5 not found"),
        ("/v1/sweeps/5/table?metric=value", StatusCode::NOT_FOUND, "sweep 5 not found"),
        ("/v1/runs/abc", StatusCode::BAD_REQUEST, "Invalid URL"),
        ("/v1/runs?status=happy", StatusCode::BAD_REQUEST, "status"),
        ("/v1/runs?colour=red", StatusCode::BAD_REQUEST, "colour"),
        ("/v1/nothing", StatusCode::NOT_FOUND, "no such route"),
    ] {
        let (got, text) = call(&router, get(uri)).await;
        assert_eq!(got, status, "{uri}: {text}");
        let error: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("{uri}: not JSON: {text}"));
        assert!(error["error"].as_str().unwrap().contains(needle), "{uri}: {text}");
    }
    let (status, text) = call(&router, post("/v1/runs/77/retry", "application/json", "")).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{text}");
}

#[tokio::test]
async fn sweeps_are_listed_counted_and_tabulated_in_every_format() {
    let (router, queue, _dir) = router(None).await;
    let body = json!({ "name": "ok", "kind": "test.sleep", "grid": { "value": [1.0, 3.0] }, "seeds": [0, 1] });
    let (status, text) = call(&router, post("/v1/sweeps", "application/json", body.to_string())).await;
    assert_eq!(status, StatusCode::CREATED, "{text}");
    let submitted: Value = serde_json::from_str(&text).unwrap();
    assert_eq!((submitted["new"].as_u64(), submitted["reused"].as_u64()), (Some(4), Some(0)));
    let sweep_id = submitted["sweep_id"].as_i64().unwrap();

    // Finish the runs as a worker would, reporting value + seed.
    let worker_id = queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["test.sleep"])).await.unwrap();
    while let Some(lease) = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap() {
        let config: Value = serde_json::from_str(&lease.config).unwrap();
        let mut output = JobOutput::default();
        output.metrics.insert("value".into(), config["value"].as_f64().unwrap() + lease.seed as f64);
        queue.complete(lease.run_id, &lease.token, &output).await.unwrap();
    }

    let (_, text) = call(&router, get(&format!("/v1/sweeps/{sweep_id}"))).await;
    let sweep: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(sweep["counts"], json!({ "succeeded": 4 }), "{text}");
    let table = |format: &str| format!("/v1/sweeps/{sweep_id}/table?rows=value&metric=value&format={format}&digits=2");
    let (status, md) = call(&router, get(&table("md"))).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(md, "| value | value |\n|---|---|\n| 1.0 | 1.50 ± 0.71 (n=2) |\n| 3.0 | 3.50 ± 0.71 (n=2) |\n");
    let (_, csv) = call(&router, get(&table("csv"))).await;
    assert_eq!(csv.lines().nth(1), Some("1.0,,value,1.5,0.7071067811865476,2,0,0,0"), "{csv}");
    let (_, tex) = call(&router, get(&table("tex"))).await;
    assert!(tex.contains("\\toprule") && tex.contains("$1.50 \\pm 0.71$ (n=2)"), "{tex}");
    let (_, json_table) = call(&router, get(&table("json"))).await;
    let parsed: Value = serde_json::from_str(&json_table).unwrap();
    assert_eq!(parsed["cells"][1]["mean"], json!(3.5));

    // `seed` labels rows or columns by the runs' seeds (stored beside the config).
    let (status, md) =
        call(&router, get(&format!("/v1/sweeps/{sweep_id}/table?rows=value&cols=seed&metric=value"))).await;
    assert_eq!(status, StatusCode::OK, "{md}");
    assert_eq!(
        md,
        "| value | value (seed=0) | value (seed=1) |\n|---|---|---|\n| 1.0 | 1.000 (n=1) | 2.000 (n=1) |\n| 3.0 | 3.000 (n=1) | 4.000 (n=1) |\n"
    );
    let (_, by_seed) = call(&router, get(&format!("/v1/sweeps/{sweep_id}/table?rows=seed&metric=value"))).await;
    assert_eq!(by_seed, "| seed | value |\n|---|---|\n| 0 | 2.000 ± 1.414 (n=2) |\n| 1 | 3.000 ± 1.414 (n=2) |\n");

    let (status, text) = call(&router, get(&format!("/v1/sweeps/{sweep_id}/table?rows=valeu&metric=value"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(text.contains("\"field\":\"rows\""), "{text}");
    let (status, text) =
        call(&router, get(&format!("/v1/sweeps/{sweep_id}/table?rows=value&metric=value&format=pdf"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{text}");

    let (_, page) = call(&router, get(&format!("/v1/runs?sweep={sweep_id}&limit=3"))).await;
    let page: Value = serde_json::from_str(&page).unwrap();
    assert_eq!(page["runs"].as_array().unwrap().len(), 3);
    assert_eq!(page["more"], Value::Bool(true));
    let after = page["cursor"].as_i64().unwrap();
    assert_eq!(Some(after), page["runs"][2]["id"].as_i64(), "the cursor is the last id listed");
    let (_, rest) = call(&router, get(&format!("/v1/runs?sweep={sweep_id}&limit=3&after={after}"))).await;
    let rest: Value = serde_json::from_str(&rest).unwrap();
    assert_eq!((rest["runs"].as_array().unwrap().len(), &rest["more"]), (1, &Value::Bool(false)));
    let last = rest["cursor"].as_i64().unwrap();
    let (_, empty) = call(&router, get(&format!("/v1/runs?sweep={sweep_id}&after={last}"))).await;
    let empty: Value = serde_json::from_str(&empty).unwrap();
    assert_eq!(
        (&empty["runs"], &empty["cursor"], &empty["more"]),
        (&serde_json::json!([]), &rest["cursor"], &Value::Bool(false))
    );
}

/// The router's routes as (method, path), read from `app()`'s source, so a route
/// added there without a document entry fails the tests below.
fn router_routes() -> BTreeSet<(String, String)> {
    let source = include_str!("../server/src/http/mod.rs");
    let app = &source[source.find("pub fn app(").expect("app() is defined")..];
    let (v1, top) = app.split_once(".nest(\"/v1\", v1)").expect("the /v1 routes are nested");
    let mut routes = BTreeSet::new();
    for (prefix, text) in [("/v1", v1), ("", top)] {
        for line in text.lines().map(str::trim_start).filter(|line| line.starts_with(".route(\"")) {
            let path = line.split('"').nth(1).expect("a quoted path");
            for method in ["get", "post", "put", "delete"] {
                if line.contains(&format!(" {method}(")) || line.contains(&format!(".{method}(")) {
                    routes.insert((method.to_owned(), format!("{prefix}{path}")));
                }
            }
        }
    }
    routes
}

/// Every `$ref` in `value`.
fn collect_refs(value: &Value, refs: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            if let Some(Value::String(reference)) = map.get("$ref") {
                refs.push(reference.clone());
            }
            map.values().for_each(|value| collect_refs(value, refs));
        }
        Value::Array(values) => values.iter().for_each(|value| collect_refs(value, refs)),
        _ => {}
    }
}

async fn openapi_document(router: &Router) -> Value {
    let (status, text) = call(router, get("/v1/openapi.json")).await;
    assert_eq!(status, StatusCode::OK);
    serde_json::from_str(&text).expect("the document is JSON")
}

/// Every operation of the document: (method, path, operation).
fn operations(document: &Value) -> Vec<(String, String, Value)> {
    let mut found = Vec::new();
    for (path, item) in document["paths"].as_object().expect("paths") {
        for (method, operation) in item.as_object().expect("a path item") {
            found.push((method.clone(), path.clone(), operation.clone()));
        }
    }
    found
}

#[tokio::test]
async fn the_openapi_document_is_valid_openapi_3_1_with_unique_operation_ids() {
    let (router, _, _dir) = router(None).await;
    let document = openapi_document(&router).await;
    let schema: Value = serde_json::from_str(include_str!("openapi/oas-3.1-schema.json")).unwrap();
    let validator = jsonschema::validator_for(&schema).expect("the OpenAPI 3.1 schema compiles");
    let errors: Vec<String> =
        validator.iter_errors(&document).map(|err| format!("{}: {err}", err.instance_path())).collect();
    assert!(errors.is_empty(), "not a valid OpenAPI 3.1 document: {errors:#?}");
    for (name, component) in document["components"]["schemas"].as_object().expect("component schemas") {
        assert!(jsonschema::meta::is_valid(component), "components.schemas.{name} is not a valid JSON Schema");
    }
    let mut refs = Vec::new();
    collect_refs(&document, &mut refs);
    assert!(!refs.is_empty());
    for reference in refs {
        let pointer = reference.strip_prefix('#').unwrap_or_else(|| panic!("`{reference}` is not local"));
        assert!(document.pointer(pointer).is_some(), "`{reference}` does not resolve");
    }
    let mut ids = BTreeSet::new();
    for (method, path, operation) in operations(&document) {
        let id = operation["operationId"].as_str().unwrap_or_else(|| panic!("{method} {path}: no operationId"));
        assert!(ids.insert(id.to_owned()), "operationId `{id}` repeats ({method} {path})");
    }
}

#[tokio::test]
async fn every_route_is_documented_with_its_real_parameter_locations_and_content_types() {
    let (router, _, _dir) = router(None).await;
    let document = openapi_document(&router).await;
    let documented: BTreeSet<(String, String)> =
        operations(&document).into_iter().map(|(method, path, _)| (method, path)).collect();
    assert_eq!(documented, router_routes(), "the document and the router disagree");

    let query_params = |method: &str, path: &str| -> BTreeSet<&str> {
        let expected: &[&str] = match (method, path) {
            ("get", "/v1/runs") => &["sweep", "status", "kind", "after", "limit"],
            ("get", "/v1/runs/{id}/metrics") => &["after", "name", "limit"],
            ("get", "/v1/runs/{id}/series") => &["after", "name", "limit"],
            ("get", "/v1/workers") => &["slurm_job"],
            ("get", "/v1/sweeps/{id}/table") => &["rows", "cols", "metric", "format", "digits"],
            _ => &[],
        };
        expected.iter().copied().collect()
    };
    for (method, path, operation) in operations(&document) {
        let in_path: BTreeSet<&str> = path.split('{').skip(1).filter_map(|part| part.split('}').next()).collect();
        let parameters = operation["parameters"].as_array().cloned().unwrap_or_default();
        let mut seen_path = BTreeSet::new();
        let mut seen_query = BTreeSet::new();
        for parameter in &parameters {
            let name = parameter["name"].as_str().unwrap();
            match parameter["in"].as_str() {
                Some("path") => {
                    assert!(in_path.contains(name), "{method} {path}: `{name}` is not in the path");
                    assert_eq!(parameter["required"], json!(true), "{method} {path}: path `{name}` is required");
                    seen_path.insert(name);
                }
                Some("query") => {
                    let required = parameter["required"] == json!(true);
                    assert_eq!(required, name == "metric", "{method} {path}: only `metric` is a required query");
                    seen_query.insert(name);
                }
                other => panic!("{method} {path}: `{name}` is in {other:?}"),
            }
        }
        assert_eq!(seen_path, in_path, "{method} {path}: path parameters");
        assert_eq!(seen_query, query_params(&method, &path), "{method} {path}: query parameters");
        if in_path.contains("id") {
            assert!(operation["responses"].get("400").is_some(), "{method} {path}: no 400 for an id beyond i64");
        }
    }
    let content_types = |pointer: &str| -> BTreeSet<String> {
        document.pointer(pointer).and_then(Value::as_object).map(|c| c.keys().cloned().collect()).unwrap_or_default()
    };
    let set = |types: &[&str]| types.iter().map(|t| t.to_string()).collect::<BTreeSet<_>>();
    assert_eq!(
        content_types("/paths/~1v1~1sweeps/post/requestBody/content"),
        set(&["application/json", "application/yaml"])
    );
    assert_eq!(
        content_types("/paths/~1v1~1sweeps~1{id}~1table/get/responses/200/content"),
        set(&["application/json", "application/x-tex", "text/csv", "text/markdown"])
    );
    assert_eq!(
        content_types("/paths/~1v1~1runs~1{id}~1artifacts~1{name}/get/responses/200/content"),
        set(&["application/octet-stream"])
    );
    let artifact = &document["paths"]["/v1/runs/{id}/artifacts/{name}"]["get"]["responses"]["200"]["content"];
    let mut schema = &artifact["application/octet-stream"]["schema"];
    if let Some(name) = schema["$ref"].as_str().and_then(|r| r.strip_prefix("#/components/schemas/")) {
        schema = &document["components"]["schemas"][name];
    }
    assert_eq!((&schema["type"], &schema["format"]), (&json!("string"), &json!("binary")), "{artifact}: {schema}");
    assert_eq!(content_types("/paths/~1healthz/get/responses/200/content"), set(&["text/plain"]));
    let limit = document["paths"]["/v1/runs"]["get"]["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "limit")
        .cloned()
        .unwrap();
    assert_eq!((&limit["schema"]["minimum"], &limit["schema"]["maximum"]), (&json!(1), &json!(1000)), "{limit}");
}

/// Sends `request` and checks the reply against the document: its status is
/// documented for `(method, template)`, its media type is one documented for that
/// status, and a JSON body validates against the documented schema.
async fn check_conforms(router: &Router, document: &Value, template: &str, request: Request<Body>) -> StatusCode {
    let method = request.method().as_str().to_lowercase();
    let uri = request.uri().to_string();
    let response = router.clone().oneshot(request).await.unwrap();
    let status = response.status();
    let media_type = response
        .headers()
        .get(header::CONTENT_TYPE)
        .map(|value| value.to_str().unwrap().split(';').next().unwrap().trim().to_owned());
    let bytes = response.into_body().collect().await.unwrap().to_bytes();
    let operation = &document["paths"][template][&method];
    assert!(operation.is_object(), "{method} {template} is not documented");
    let documented = &operation["responses"][status.as_str()];
    assert!(documented.is_object(), "{method} {uri}: {status} is not documented");
    let Some(media_type) = media_type else {
        assert!(bytes.is_empty() && documented.get("content").is_none(), "{method} {uri}: a body without a type");
        return status;
    };
    let content = &documented["content"][&media_type];
    assert!(content.is_object(), "{method} {uri}: {status} {media_type} is not documented: {documented}");
    if media_type == "application/json" {
        let body: Value = serde_json::from_slice(&bytes).unwrap_or_else(|_| panic!("{method} {uri}: not JSON"));
        let schema = json!({ "components": document["components"], "allOf": [content["schema"]] });
        let validator = jsonschema::validator_for(&schema).expect("a response schema compiles");
        let errors: Vec<String> = validator.iter_errors(&body).map(|err| err.to_string()).collect();
        assert!(errors.is_empty(), "{method} {uri}: {status} body does not match its schema: {errors:?}\n{body}");
    }
    status
}

#[tokio::test]
async fn replies_match_the_documented_statuses_content_types_and_schemas() {
    let (router, queue, _dir) = router(None).await;
    let document = openapi_document(&router).await;
    let sweep = json!({ "name": "doc", "kind": "test.sleep", "grid": { "value": [1.0, 2.0] } }).to_string();
    let status = check_conforms(&router, &document, "/v1/sweeps", post("/v1/sweeps", "application/json", sweep)).await;
    assert_eq!(status, StatusCode::CREATED);
    let several = "name: a\nkind: test.sleep\n---\nname: b\nkind: test.sleep\nbase: { value: 5 }\n";
    let status =
        check_conforms(&router, &document, "/v1/sweeps", post("/v1/sweeps", "application/yaml", several)).await;
    assert_eq!(status, StatusCode::CREATED);
    let worker_id = queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["test.sleep"])).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a queued run");
    queue.put_artifact(lease.run_id, &lease.token, "blob.bin", b"bytes").await.unwrap();
    let points = [(0, "loss".into(), 2.0), (1, "loss".into(), 1.0), (0, "lr".into(), 0.1)];
    queue.report_metrics(lease.run_id, &lease.token, &points).await.unwrap();
    let mut output = JobOutput::default();
    output.metrics.insert("value".into(), 1.0);
    queue.complete(lease.run_id, &lease.token, &output).await.unwrap();
    let run = lease.run_id;

    let beyond = "9223372036854775808";
    let gets: Vec<(&str, String, StatusCode)> = vec![
        ("/healthz", "/healthz".into(), StatusCode::OK),
        ("/v1/openapi.json", "/v1/openapi.json".into(), StatusCode::OK),
        ("/v1/kinds", "/v1/kinds".into(), StatusCode::OK),
        ("/v1/sweeps", "/v1/sweeps".into(), StatusCode::OK),
        ("/v1/sweeps/{id}", "/v1/sweeps/1".into(), StatusCode::OK),
        ("/v1/sweeps/{id}", "/v1/sweeps/99".into(), StatusCode::NOT_FOUND),
        ("/v1/sweeps/{id}", format!("/v1/sweeps/{beyond}"), StatusCode::BAD_REQUEST),
        ("/v1/sweeps/{id}/table", "/v1/sweeps/1/table?rows=value&metric=value".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/table", "/v1/sweeps/1/table?metric=value&format=csv".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/table", "/v1/sweeps/1/table?metric=value&format=tex".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/table", "/v1/sweeps/1/table?metric=value&format=json".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/table", "/v1/sweeps/1/table?metric=value&digits=13".into(), StatusCode::BAD_REQUEST),
        ("/v1/sweeps/{id}/table", format!("/v1/sweeps/{beyond}/table?metric=x"), StatusCode::BAD_REQUEST),
        ("/v1/runs", "/v1/runs".into(), StatusCode::OK),
        ("/v1/runs", "/v1/runs?status=succeeded&limit=1000&after=0&sweep=1&kind=test.sleep".into(), StatusCode::OK),
        ("/v1/runs", "/v1/runs?limit=0".into(), StatusCode::BAD_REQUEST),
        ("/v1/runs", "/v1/runs?limit=1001".into(), StatusCode::BAD_REQUEST),
        ("/v1/runs", "/v1/runs?limit=2147483648".into(), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}", format!("/v1/runs/{run}"), StatusCode::OK),
        ("/v1/runs/{id}", format!("/v1/runs/{beyond}"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/metrics", format!("/v1/runs/{run}/metrics?name=value"), StatusCode::OK),
        ("/v1/runs/{id}/metrics", format!("/v1/runs/{run}/metrics?after=1&name=loss&limit=2"), StatusCode::OK),
        ("/v1/runs/{id}/metrics", format!("/v1/runs/{run}/metrics?limit=100001"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/metrics", format!("/v1/runs/{beyond}/metrics"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/series", format!("/v1/runs/{run}/series"), StatusCode::OK),
        ("/v1/runs/{id}/series", format!("/v1/runs/{run}/series?after=1&name=loss&limit=2"), StatusCode::OK),
        ("/v1/runs/{id}/series", format!("/v1/runs/{run}/series?after=-1"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/series", format!("/v1/runs/{run}/series?limit=0"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/series", "/v1/runs/99/series".into(), StatusCode::NOT_FOUND),
        ("/v1/runs/{id}/series", format!("/v1/runs/{beyond}/series"), StatusCode::BAD_REQUEST),
        ("/v1/sweeps/{id}/fields", "/v1/sweeps/1/fields".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/fields", "/v1/sweeps/99/fields".into(), StatusCode::NOT_FOUND),
        ("/v1/sweeps/{id}/fields", format!("/v1/sweeps/{beyond}/fields"), StatusCode::BAD_REQUEST),
        ("/v1/models", "/v1/models".into(), StatusCode::OK),
        ("/v1/runs/{id}/artifacts/{name}", format!("/v1/runs/{run}/artifacts/blob.bin"), StatusCode::OK),
        ("/v1/runs/{id}/artifacts/{name}", format!("/v1/runs/{run}/artifacts/none"), StatusCode::NOT_FOUND),
        ("/v1/runs/{id}/artifacts/{name}", format!("/v1/runs/{beyond}/artifacts/x"), StatusCode::BAD_REQUEST),
        ("/v1/aliases", "/v1/aliases".into(), StatusCode::OK),
        ("/v1/aliases/{name}", "/v1/aliases/none".into(), StatusCode::NOT_FOUND),
    ];
    for (template, uri, expected) in gets {
        assert_eq!(check_conforms(&router, &document, template, get(&uri)).await, expected, "GET {uri}");
    }
    let posts: Vec<(&str, String, StatusCode)> = vec![
        ("/v1/sweeps/{id}/cancel", "/v1/sweeps/2/cancel".into(), StatusCode::OK),
        ("/v1/sweeps/{id}/cancel", format!("/v1/sweeps/{beyond}/cancel"), StatusCode::BAD_REQUEST),
        ("/v1/runs/{id}/cancel", format!("/v1/runs/{run}/cancel"), StatusCode::OK),
        ("/v1/runs/{id}/retry", format!("/v1/runs/{run}/retry"), StatusCode::CONFLICT),
        ("/v1/runs/{id}/retry", format!("/v1/runs/{beyond}/retry"), StatusCode::BAD_REQUEST),
        ("/v1/sweeps", "/v1/sweeps".into(), StatusCode::BAD_REQUEST),
    ];
    for (template, uri, expected) in posts {
        let request = post(&uri, "application/yaml", "");
        assert_eq!(check_conforms(&router, &document, template, request).await, expected, "POST {uri}");
    }
    let put = put_json("/v1/aliases/x", &format!("{{\"run_id\": {run}}}"));
    assert_eq!(check_conforms(&router, &document, "/v1/aliases/{name}", put).await, StatusCode::UNPROCESSABLE_ENTITY);
    let delete = Request::delete("/v1/aliases/x").body(Body::empty()).unwrap();
    assert_eq!(check_conforms(&router, &document, "/v1/aliases/{name}", delete).await, StatusCode::NOT_FOUND);
    assert_eq!(call(&router, get("/healthz")).await, (StatusCode::OK, "ok".to_owned()));
}

#[tokio::test]
async fn every_route_needs_the_token_when_one_is_set() {
    let (router, _, _dir) = router(Some("s3cret")).await;
    for uri in ["/healthz", "/v1/sweeps", "/v1/openapi.json"] {
        let (status, text) = call(&router, get(uri)).await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{uri}: {text}");
        let wrong = Request::get(uri).header(header::AUTHORIZATION, "Bearer guess").body(Body::empty()).unwrap();
        assert_eq!(call(&router, wrong).await.0, StatusCode::UNAUTHORIZED);
        let right = Request::get(uri).header(header::AUTHORIZATION, "Bearer s3cret").body(Body::empty()).unwrap();
        assert_eq!(call(&router, right).await.0, StatusCode::OK, "{uri}");
    }
}

/// A table's `seed` names the run's seed, so no kind may take a top-level `seed` field.
#[test]
fn no_kind_takes_a_top_level_seed_which_tables_read_as_the_runs() {
    let registry = relnav_worker::job::Registry::standard();
    for kind in registry.kinds() {
        let err = kind.prepare(&json!({ relnav_server::table::SEED_PATH: 1 })).expect_err(kind.name());
        assert!(err.to_string().contains("unknown field `seed`"), "{}: {err}", kind.name());
    }
}

#[test]
fn every_experiment_file_validates_against_the_standard_kinds() {
    let registry = relnav_worker::job::Registry::standard();
    let folder = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    let mut checked = 0;
    for entry in std::fs::read_dir(&folder).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|ext| ext != "yaml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for document in relnav_server::client::sweep_documents(&text).unwrap() {
            let spec = relnav_server::sweep::SweepSpec::parse(
                document.to_string().as_bytes(),
                relnav_server::sweep::Format::Json,
            )
            .unwrap_or_else(|err| panic!("{}: {err:?}", path.display()));
            let runs = spec.expand(&registry, 10_000).unwrap_or_else(|err| panic!("{}: {err:?}", path.display()));
            assert!(!runs.is_empty());
            checked += 1;
        }
    }
    assert!(0 < checked, "no sweep found under {}", folder.display());
}

fn put_json(uri: &str, body: &str) -> Request<Body> {
    Request::put(uri).header(header::CONTENT_TYPE, "application/json").body(Body::from(body.to_owned())).unwrap()
}

/// The error's status and named field, checking the body is the JSON error shape.
async fn refused(router: &Router, request: Request<Body>) -> (StatusCode, Option<String>, String) {
    let (status, text) = call(router, request).await;
    let error: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
    (status, error["field"].as_str().map(str::to_owned), error["error"].as_str().unwrap_or_default().to_owned())
}

#[tokio::test]
async fn aliases_name_succeeded_training_runs_and_refuse_everything_else() {
    let (router, queue, _dir) = router(None).await;
    let train =
        "name: t\nkind: predict.train\nbase: { dataset: { name: synthetic }, train: { epochs: 1 } }\nseeds: [0, 1, 2]";
    let trained = queue.submit(&support::spec(train)).await.unwrap().run_ids;
    let other =
        queue.submit(&support::spec("name: s\nkind: test.sleep\nbase: { sleep_ms: 1 }")).await.unwrap().run_ids[0];
    let worker_id =
        queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["predict.train", "test.sleep"])).await.unwrap();

    // Not succeeded yet: 409, and nothing is stored.
    let (status, _, error) =
        refused(&router, put_json("/v1/aliases/eth-full", &format!("{{\"run_id\": {}}}", trained[0]))).await;
    assert_eq!(status, StatusCode::CONFLICT, "{error}");
    assert!(error.contains("queued"), "{error}");
    let checkpoint = relnav_worker::predict::serving::untrained_checkpoint(Preset::Scg, 8, 12).unwrap();
    while let Some(lease) = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap() {
        // The third run's checkpoint is not one.
        let bytes = if lease.run_id == trained[2] { b"weights".to_vec() } else { checkpoint.clone() };
        if lease.kind == "predict.train" {
            queue.put_artifact(lease.run_id, &lease.token, "checkpoint.best.bpk", &bytes).await.unwrap();
        }
        queue.complete(lease.run_id, &lease.token, &JobOutput::default()).await.unwrap();
    }
    let (status, text) =
        call(&router, put_json("/v1/aliases/eth-full", &format!("{{\"run_id\": {}}}", trained[0]))).await;
    assert_eq!(status, StatusCode::OK, "{text}");
    let first: Value = serde_json::from_str(&text).unwrap();
    assert_eq!((first["name"].as_str(), first["run_id"].as_i64()), (Some("eth-full"), Some(trained[0])));

    let cases: Vec<(String, String, StatusCode, Option<&str>, &str)> = vec![
        (
            "42".into(),
            format!("{{\"run_id\": {}}}", trained[1]),
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("name"),
            "start with a letter",
        ),
        (
            "constant-velocity".into(),
            format!("{{\"run_id\": {}}}", trained[1]),
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("name"),
            "built-in",
        ),
        (
            "a%20b".into(),
            format!("{{\"run_id\": {}}}", trained[1]),
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("name"),
            "only letters",
        ),
        (
            "x".repeat(65),
            format!("{{\"run_id\": {}}}", trained[1]),
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("name"),
            "1 to 64",
        ),
        (
            "eth-full".into(),
            format!("{{\"run_id\": {other}}}"),
            StatusCode::UNPROCESSABLE_ENTITY,
            Some("run_id"),
            "test.sleep",
        ),
        ("eth-full".into(), "{\"run_id\": 999}".into(), StatusCode::NOT_FOUND, None, "run 999 not found"),
        ("eth-full".into(), format!("{{\"run_id\": {}}}", trained[2]), StatusCode::CONFLICT, None, "does not load"),
        ("eth-full".into(), "{\"run_id\": \"one\"}".into(), StatusCode::BAD_REQUEST, Some("run_id"), "invalid type"),
        ("eth-full".into(), "{\"run\": 1}".into(), StatusCode::BAD_REQUEST, Some("run"), "unknown field `run`"),
        ("eth-full".into(), "{".into(), StatusCode::BAD_REQUEST, None, "body"),
    ];
    for (name, body, expected, field, needle) in cases {
        let (status, got_field, error) = refused(&router, put_json(&format!("/v1/aliases/{name}"), &body)).await;
        assert_eq!((status, got_field.as_deref()), (expected, field), "{name} {body}: {error}");
        assert!(error.contains(needle), "{name} {body}: {error}");
    }
    // Every refusal left the alias where it was.
    let (_, text) = call(&router, get("/v1/aliases")).await;
    let listed: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(listed.as_array().map(Vec::len), Some(1), "{text}");
    assert_eq!(listed[0]["run_id"].as_i64(), Some(trained[0]), "{text}");

    // Moving it keeps its creation time; removing it leaves the run.
    let (status, text) =
        call(&router, put_json("/v1/aliases/eth-full", &format!("{{\"run_id\": {}}}", trained[1]))).await;
    assert_eq!(status, StatusCode::OK, "{text}");
    let moved: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(moved["run_id"].as_i64(), Some(trained[1]));
    assert_eq!(moved["created_at_ms"], first["created_at_ms"]);
    let (_, text) = call(&router, get("/v1/aliases/eth-full")).await;
    assert_eq!(serde_json::from_str::<Value>(&text).unwrap()["run_id"].as_i64(), Some(trained[1]), "{text}");
    let delete = || Request::delete("/v1/aliases/eth-full").body(Body::empty()).unwrap();
    assert_eq!(call(&router, delete()).await.0, StatusCode::NO_CONTENT);
    assert_eq!(refused(&router, delete()).await.0, StatusCode::NOT_FOUND);
    assert_eq!(refused(&router, get("/v1/aliases/eth-full")).await.0, StatusCode::NOT_FOUND);
    assert_eq!(call(&router, get(&format!("/v1/runs/{}", trained[1]))).await.0, StatusCode::OK);
}

#[tokio::test]
async fn deeply_nested_bodies_are_refused_in_well_under_a_second() {
    // The coordinator's default body limit: bodies this size must be cheap to refuse.
    let (router, _, _dir) = router_with_body_limit(None, 4 << 20).await;
    let depth = 50_000; // 100 KB of brackets; serde_yaml_ng alone took seconds on it
    let sequences = format!("name: a\nkind: test.sleep\ngrid: {{ steps: {}{} }}", "[".repeat(depth), "]".repeat(depth));
    let mappings = format!("name: a\nkind: test.sleep\nbase: {}1{}", "{a: ".repeat(depth / 2), "}".repeat(depth / 2));
    let json =
        format!("{{\"name\": \"a\", \"kind\": \"test.sleep\", \"base\": {}{}}}", "[".repeat(depth), "]".repeat(depth));
    for (body, content_type) in
        [(sequences, "application/yaml"), (mappings, "application/yaml"), (json, "application/json")]
    {
        assert!(100_000 <= body.len());
        let started = std::time::Instant::now();
        let (status, text) = call(&router, post("/v1/sweeps", content_type, body)).await;
        let elapsed = started.elapsed();
        assert_eq!(status, StatusCode::BAD_REQUEST, "{text}");
        assert!(text.contains("nested deeper than 32 levels"), "{text}");
        assert!(elapsed < Duration::from_secs(1), "{content_type}: refused after {elapsed:?}");
    }
    let (_, sweeps) = call(&router, get("/v1/sweeps")).await;
    assert_eq!(sweeps, "[]");
}

#[tokio::test]
async fn values_no_run_could_use_are_refused_naming_the_field() {
    let (router, _, _dir) = router_with_body_limit(None, 4 << 20).await;
    let yaml = "application/yaml";
    let invalid = StatusCode::UNPROCESSABLE_ENTITY;
    let huge_name = format!("name: {}\nkind: test.sleep", "n".repeat(300));
    let cases: Vec<(String, StatusCode, Option<&str>, &str)> = vec![
        (
            "name: a\nkind: nav.eval\nbase: { episodes: 9223372036854775808 }".into(),
            invalid,
            Some("base.episodes"),
            "outside",
        ),
        (
            "name: a\nkind: nav.eval\nbase: { orca: { time_horizon: -1 } }".into(),
            invalid,
            Some("base.orca.time_horizon"),
            "positive",
        ),
        ("name: a\nkind: test.sleep\nrequires: { cpus: 1000000 }".into(), invalid, Some("requires.cpus"), "1..=1024"),
        ("name: a\nkind: test.sleep\nrequires: { cpus: 0 }".into(), invalid, Some("requires.cpus"), "1..=1024"),
        ("name: \"a\\0b\"\nkind: test.sleep".into(), invalid, Some("name"), "control characters"),
        (huge_name, invalid, Some("name"), "at most 200 characters"),
        (
            format!("name: {}\nkind: test.sleep", "n".repeat((4 << 20) - 64)),
            StatusCode::BAD_REQUEST,
            Some("name"),
            "over the limit",
        ),
        ("name: a\nkind: test.sleep\nname: b".into(), StatusCode::BAD_REQUEST, Some("name"), "duplicate key `name`"),
        (
            "name: a\nkind: test.sleep\nbase: { steps: 1, steps: 2 }".into(),
            StatusCode::BAD_REQUEST,
            Some("base.steps"),
            "duplicate key `steps`",
        ),
        (
            "{\"name\": \"a\", \"kind\": \"test.sleep\", \"kind\": \"test.sleep\"}".into(),
            StatusCode::BAD_REQUEST,
            Some("kind"),
            "duplicate key",
        ),
    ];
    for (body, status, field, needle) in cases {
        let content_type = if body.starts_with('{') { "application/json" } else { yaml };
        let shown: String = body.chars().take(80).collect();
        let (got, text) = call(&router, post("/v1/sweeps", content_type, body)).await;
        assert_eq!(got, status, "{shown}: {text}");
        let error: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
        assert_eq!(error["field"].as_str(), field, "{shown}: {text}");
        assert!(error["error"].as_str().unwrap().contains(needle), "{shown}: {text}");
    }
    let (_, sweeps) = call(&router, get("/v1/sweeps")).await;
    assert_eq!(sweeps, "[]", "a refused sweep stores nothing");
}

#[tokio::test]
async fn errors_quote_a_bounded_prefix_of_a_bad_value() {
    let (router, _, _dir) = router_with_body_limit(None, 4 << 20).await;
    let bad = "z".repeat(60_000);
    for body in [
        format!("name: a\nkind: {bad}"),
        format!("name: a\nkind: test.sleep\nbase: {{ {}: 1 }}", "k".repeat(200)),
        format!("name: a\nkind: test.sleep\nbase: {{ steps: \"{bad}\" }}"),
    ] {
        let (status, text) = call(&router, post("/v1/sweeps", "application/yaml", body)).await;
        assert!(status.is_client_error(), "{status}");
        assert!(text.len() < 2048, "{} bytes: {}", text.len(), &text[..200]);
        let error: Value = serde_json::from_str(&text).unwrap_or_else(|_| panic!("not JSON: {text}"));
        assert!(error["error"].as_str().is_some(), "{text}");
    }
}

#[tokio::test]
async fn a_yaml_body_of_several_documents_makes_every_sweep_or_none() {
    let (router, _, _dir) = router(None).await;
    let two = "name: first\nkind: test.sleep\n---\nname: second\nkind: test.sleep\ngrid: { value: [7, 8] }\n";
    let (status, text) = call(&router, post("/v1/sweeps", "application/yaml", two)).await;
    assert_eq!(status, StatusCode::CREATED, "{text}");
    let reply: Value = serde_json::from_str(&text).unwrap();
    let sweeps = reply.as_array().unwrap_or_else(|| panic!("one reply per document: {text}"));
    assert_eq!(sweeps.len(), 2, "{text}");
    assert_eq!((sweeps[0]["new"].as_u64(), sweeps[1]["new"].as_u64()), (Some(1), Some(2)), "{text}");
    let (_, listed) = call(&router, get("/v1/sweeps")).await;
    let listed: Value = serde_json::from_str(&listed).unwrap();
    let mut names: Vec<&str> = listed.as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["first", "second"]);

    // The second document is bad: the first is not stored either.
    let (fresh, _, _fresh_dir) = self::router(None).await;
    let bad_second = "name: ok\nkind: test.sleep\n---\nname: bad\nkind: test.sleep\nbase: { steps: 0 }\n";
    check_refused(
        &fresh,
        bad_second,
        "application/yaml",
        StatusCode::UNPROCESSABLE_ENTITY,
        Some("base.steps"),
        "document 2",
    )
    .await;
}

#[tokio::test]
async fn table_paths_that_are_not_plain_keys_are_a_400_not_a_500() {
    let (router, _, _dir) = router(None).await;
    let body = json!({ "name": "ok", "kind": "test.sleep" });
    let (status, text) = call(&router, post("/v1/sweeps", "application/json", body.to_string())).await;
    assert_eq!(status, StatusCode::CREATED, "{text}");
    let id = serde_json::from_str::<Value>(&text).unwrap()["sweep_id"].as_i64().unwrap();
    for (query, field) in [
        ("rows=%00&metric=x", "rows"),
        ("cols=%00&metric=x", "cols"),
        ("rows=a%00b&metric=x", "rows"),
        ("rows=a&metric=%00", "metric"),
        ("rows=a%5B0%5D&metric=x", "rows"),
        ("rows=%24.a&metric=x", "rows"),
        ("rows=a%22b&metric=x", "rows"),
    ] {
        let (status, field_got, error) = refused(&router, get(&format!("/v1/sweeps/{id}/table?{query}"))).await;
        assert_eq!((status, field_got.as_deref()), (StatusCode::BAD_REQUEST, Some(field)), "{query}: {error}");
    }
}

/// GETs `uri` expecting 200 and a JSON body.
async fn get_ok(router: &Router, uri: &str) -> Value {
    let (status, text) = call(router, get(uri)).await;
    assert_eq!(status, StatusCode::OK, "{uri}: {text}");
    serde_json::from_str(&text).unwrap_or_else(|_| panic!("{uri}: not JSON: {text}"))
}

/// A series reply's points as (name, step, value), in reply order.
fn series_points(page: &Value) -> Vec<(String, u64, f64)> {
    let mut points = Vec::new();
    for series in page["series"].as_array().expect("series") {
        let (steps, values) = (series["steps"].as_array().unwrap(), series["values"].as_array().unwrap());
        assert_eq!(steps.len(), values.len(), "{series}");
        for (step, value) in steps.iter().zip(values) {
            points.push((series["name"].as_str().unwrap().to_owned(), step.as_u64().unwrap(), value.as_f64().unwrap()));
        }
    }
    points
}

#[tokio::test]
async fn series_return_only_points_after_the_cursor_grouped_by_name_and_paged_at_the_limit() {
    let (router, queue, _dir) = router(None).await;
    let run = queue.submit(&support::spec("name: s\nkind: test.sleep")).await.unwrap().run_ids[0];
    let uri = |query: &str| format!("/v1/runs/{run}/series{query}");
    assert_eq!(get_ok(&router, &uri("")).await, json!({ "series": [], "cursor": 0, "more": false }));

    let worker_id = queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["test.sleep"])).await.unwrap();
    let first = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a queued run");
    let points = [(0, "loss".into(), 3.0), (0, "lr".into(), 0.1), (1, "loss".into(), 2.0), (2, "loss".into(), 1.5)];
    queue.report_metrics(run, &first.token, &points).await.unwrap();
    let page = get_ok(&router, &uri("")).await;
    assert_eq!(
        page["series"],
        json!([
            { "name": "loss", "steps": [0, 1, 2], "values": [3.0, 2.0, 1.5] },
            { "name": "lr", "steps": [0], "values": [0.1] },
        ]),
        "{page}"
    );
    assert_eq!(page["more"], json!(false));
    let cursor = page["cursor"].as_i64().unwrap();
    assert!(0 < cursor, "{page}");
    // Nothing new: the cursor stays.
    let unchanged = get_ok(&router, &uri(&format!("?after={cursor}"))).await;
    assert_eq!(unchanged, json!({ "series": [], "cursor": cursor, "more": false }));

    // The run resumes in a second attempt that repeats step 2: only the new points
    // come back, in the order they were reported.
    queue.release(run, &first.token).await.unwrap();
    let second = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("requeued");
    let points = [(2, "loss".into(), 1.4), (3, "loss".into(), 1.2), (1, "lr".into(), 0.05)];
    queue.report_metrics(run, &second.token, &points).await.unwrap();
    let new = get_ok(&router, &uri(&format!("?after={cursor}"))).await;
    let expected = vec![("loss".into(), 2, 1.4), ("loss".into(), 3, 1.2), ("lr".into(), 1, 0.05)];
    assert_eq!(series_points(&new), expected, "{new}");
    assert_eq!(new["more"], json!(false));
    assert!(cursor < new["cursor"].as_i64().unwrap(), "{new}");
    let loss = get_ok(&router, &uri("?name=loss")).await;
    assert_eq!(
        loss["series"],
        json!([{ "name": "loss", "steps": [0, 1, 2, 2, 3], "values": [3.0, 2.0, 1.5, 1.4, 1.2] }])
    );
    // A filtered cursor is the filtered series' last point: the later `lr` point is past it,
    // and polling the name from there brings nothing.
    let loss_cursor = loss["cursor"].as_i64().unwrap();
    assert!(cursor < loss_cursor && loss_cursor < new["cursor"].as_i64().unwrap(), "{loss} {new}");
    let nothing = get_ok(&router, &uri(&format!("?name=loss&after={loss_cursor}"))).await;
    assert_eq!(nothing, json!({ "series": [], "cursor": loss_cursor, "more": false }));

    // Paged at a limit of 3: every point exactly once, in report order, `more` until the last page.
    let (mut after, mut paged, mut pages) = (0, Vec::new(), 0);
    loop {
        let page = get_ok(&router, &uri(&format!("?after={after}&limit=3"))).await;
        let points = series_points(&page);
        assert!(points.len() <= 3, "{page}");
        paged.extend(points);
        pages += 1;
        after = page["cursor"].as_i64().unwrap();
        if page["more"] == json!(false) {
            break;
        }
    }
    assert_eq!((pages, paged.len(), after), (3, 7, new["cursor"].as_i64().unwrap()));
    let in_order = get_ok(&router, &uri("?limit=3")).await;
    let expected = vec![("loss".into(), 0, 3.0), ("loss".into(), 1, 2.0), ("lr".into(), 0, 0.1)];
    assert_eq!((series_points(&in_order), &in_order["more"]), (expected, &json!(true)), "{in_order}");
    // A page holding exactly the last points says there is no more.
    let last = get_ok(&router, &uri(&format!("?after={cursor}&limit=3"))).await;
    assert_eq!((series_points(&last).len(), &last["more"]), (3, &json!(false)), "{last}");

    for (query, field) in
        [("?after=-1", "after"), ("?limit=0", "limit"), ("?limit=500001", "limit"), ("?limit=-2", "limit")]
    {
        let (status, text) = call(&router, get(&uri(query))).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{query}: {text}");
        let error: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(error["field"], json!(field), "{query}: {text}");
    }
    let (status, text) = call(&router, get("/v1/runs/77/series")).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{text}");
    assert!(serde_json::from_str::<Value>(&text).unwrap()["error"].as_str().unwrap().contains("run 77 not found"));
}

#[tokio::test]
async fn a_body_over_the_runs_of_a_request_is_refused_whole_naming_the_field() {
    let (router, queue, _dir) = router(None).await;
    let cap = queue.settings().max_runs_per_request;
    let values: Vec<String> = (0..100).map(|value| value.to_string()).collect();
    let document = |steps: usize| {
        format!(
            "name: s{steps}\nkind: test.sleep\nbase: {{ steps: {steps} }}\ngrid: {{ value: [{}] }}",
            values.join(", ")
        )
    };
    // Documents of 100 runs each, within the per-sweep bound, one more than fills the request.
    let body: Vec<String> = (1..=cap / 100 + 1).map(document).collect();
    let needle = format!("the request expands to {} runs, over max_runs_per_request ({cap})", cap + 100);
    check_refused(
        &router,
        &body.join("\n---\n"),
        "application/yaml",
        StatusCode::UNPROCESSABLE_ENTITY,
        Some("grid"),
        &needle,
    )
    .await;
    assert_eq!(queue.runs(&RunFilter { limit: 10, ..RunFilter::default() }).await.unwrap().runs.len(), 0);
}

/// A metrics reply's points as (attempt, name, step, value), in reply order.
fn metric_points(page: &Value) -> Vec<(u64, String, u64, f64)> {
    let points = page["points"].as_array().unwrap_or_else(|| panic!("no points: {page}"));
    let point = |p: &Value| {
        Some((p["attempt"].as_u64()?, p["name"].as_str()?.to_owned(), p["step"].as_u64()?, p["value"].as_f64()?))
    };
    points.iter().map(|p| point(p).unwrap_or_else(|| panic!("a bad point: {p}"))).collect()
}

#[tokio::test]
async fn metric_points_are_paged_by_cursor_each_point_once_and_a_reply_without_limit_is_bounded() {
    let (router, queue, _dir) = router(None).await;
    let run = queue.submit(&support::spec("name: m\nkind: test.sleep")).await.unwrap().run_ids[0];
    let uri = |query: &str| format!("/v1/runs/{run}/metrics{query}");
    assert_eq!(get_ok(&router, &uri("")).await, json!({ "points": [], "cursor": 0, "more": false }));

    // Five points more than the documented default page of 10,000, in two attempts.
    let worker_id = queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["test.sleep"])).await.unwrap();
    let point = |i: u64| (i / 2, ["loss", "lr"][i as usize % 2].to_owned(), i as f64 / 4.0);
    let mut reported = Vec::new();
    for points in [0..5_000, 5_000..10_005] {
        let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a queued run");
        let batch: Vec<(u64, String, f64)> = points.map(point).collect();
        queue.report_metrics(run, &lease.token, &batch).await.unwrap();
        queue.release(run, &lease.token).await.unwrap();
        reported.extend(batch.into_iter().map(|(step, name, value)| (u64::from(lease.attempt), name, step, value)));
    }

    // Without `limit`, a reply holds the default page, in report order, and says more follow.
    let bounded = get_ok(&router, &uri("")).await;
    assert_eq!((metric_points(&bounded), &bounded["more"]), (reported[..10_000].to_vec(), &json!(true)));

    // Followed by cursor at a limit of 3,000: every point exactly once, in report order.
    let (mut after, mut paged, mut pages) = (0, Vec::new(), 0);
    loop {
        let page = get_ok(&router, &uri(&format!("?after={after}&limit=3000"))).await;
        let points = metric_points(&page);
        assert!(points.len() <= 3000, "{}", points.len());
        paged.extend(points);
        pages += 1;
        after = page["cursor"].as_i64().unwrap();
        if page["more"] == json!(false) {
            break;
        }
    }
    assert_eq!((pages, &paged), (4, &reported));
    let nothing = get_ok(&router, &uri(&format!("?after={after}"))).await;
    assert_eq!(nothing, json!({ "points": [], "cursor": after, "more": false }));
    let lr = get_ok(&router, &uri("?name=lr&limit=100000")).await;
    let expected: Vec<_> = reported.iter().filter(|p| p.1 == "lr").cloned().collect();
    assert_eq!((metric_points(&lr), &lr["more"]), (expected, &json!(false)));

    for (query, field) in
        [("?after=-1", "after"), ("?limit=0", "limit"), ("?limit=100001", "limit"), ("?limit=-2", "limit")]
    {
        let (status, text) = call(&router, get(&uri(query))).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{query}: {text}");
        let error: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(error["field"], json!(field), "{query}: {text}");
    }
}

#[tokio::test]
async fn sweep_fields_are_the_grid_paths_and_the_numeric_metrics_of_succeeded_runs() {
    let (router, queue, _dir) = router(None).await;
    let body =
        json!({ "name": "f", "kind": "test.sleep", "grid": { "value": [1.0, 2.0], "steps": [1] }, "seeds": [0] });
    let (status, text) = call(&router, post("/v1/sweeps", "application/json", body.to_string())).await;
    assert_eq!(status, StatusCode::CREATED, "{text}");
    let sweep_id = serde_json::from_str::<Value>(&text).unwrap()["sweep_id"].as_i64().unwrap();
    let fields = format!("/v1/sweeps/{sweep_id}/fields");
    assert_eq!(get_ok(&router, &fields).await, json!({ "config_paths": ["steps", "value"], "metrics": [] }));

    // One run succeeds with two numeric metrics and one that is not a number (NaN is
    // stored as null); the other fails: only the first's numeric names count.
    let worker_id = queue.register_worker(&WorkerInfo::on_host("t", 2, "t", &["test.sleep"])).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a queued run");
    let mut output = JobOutput::default();
    output.metrics.insert("value".into(), 1.0);
    output.metrics.insert("loss".into(), 0.5);
    output.metrics.insert("broken".into(), f64::NAN);
    queue.complete(lease.run_id, &lease.token, &output).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a second run");
    let failure = relnav_server::queue::Failure { error: "no".into(), retryable: false, cancelled: false };
    queue.fail(lease.run_id, &lease.token, &failure).await.unwrap();
    assert_eq!(
        get_ok(&router, &fields).await,
        json!({ "config_paths": ["steps", "value"], "metrics": ["loss", "value"] })
    );

    let (status, text) = call(&router, get("/v1/sweeps/5/fields")).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{text}");
    assert!(serde_json::from_str::<Value>(&text).unwrap()["error"].as_str().unwrap().contains("sweep 5 not found"));
}

#[tokio::test]
async fn models_list_the_built_in_model_without_a_run() {
    let (router, _, _dir) = router(None).await;
    let models = get_ok(&router, "/v1/models").await;
    let models = models.as_array().expect("a list");
    let built_in = models.iter().find(|model| model["name"] == "constant-velocity").expect("the built-in model");
    assert_eq!(
        (&built_in["run_id"], &built_in["config"], &built_in["metrics"]),
        (&Value::Null, &Value::Null, &json!({}))
    );
    for field in ["history_len", "max_agents", "max_horizon", "max_samples", "max_sample_values"] {
        assert!(0 < built_in[field].as_u64().unwrap_or(0), "{field}: {built_in}");
    }
    assert!(built_in["description"].as_str().unwrap().contains("constant velocity"), "{built_in}");
}
