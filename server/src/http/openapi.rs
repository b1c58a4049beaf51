//! The OpenAPI 3.1 document of the REST API, generated from the handlers' and
//! types' annotations by utoipa and served at `/v1/openapi.json`.
//!
//! Every route of the router must be listed here (`tests/rest.rs` checks both ways,
//! and validates the document against the OpenAPI 3.1 schema).

use axum::Json;
use utoipa::openapi::{ContentBuilder, Ref, ResponseBuilder};
use utoipa::{Modify, OpenApi};

use super::{aliases, imports, models, runs, sweeps, workers};

#[derive(OpenApi)]
#[openapi(
    info(title = "relnav", description = "Sweeps, runs and result tables of the relnav experiment server"),
    paths(
        sweeps::submit,
        sweeps::list,
        sweeps::get,
        sweeps::cancel,
        sweeps::table,
        sweeps::fields,
        sweeps::kinds,
        imports::import,
        runs::list,
        runs::get,
        runs::metrics,
        runs::series,
        runs::retry,
        runs::cancel,
        runs::artifact,
        aliases::list,
        aliases::get,
        aliases::set,
        aliases::remove,
        models::list,
        workers::list,
        document,
        super::healthz,
    ),
    components(schemas(super::ErrorBody, crate::table::TableFormat, crate::queue::RunStatus)),
    modifiers(&Unauthorized)
)]
struct ApiDoc;

/// Adds the 401 that every route gives when the server has a token and the request
/// does not carry it. (No security scheme is declared: a server started without
/// `--token` needs none.)
struct Unauthorized;

impl Modify for Unauthorized {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let response = ResponseBuilder::new()
            .description("the server has a token and the request does not carry it")
            .content("application/json", ContentBuilder::new().schema(Some(Ref::from_schema_name("ErrorBody"))).build())
            .build();
        for item in openapi.paths.paths.values_mut() {
            let operations = [&mut item.get, &mut item.put, &mut item.post, &mut item.delete];
            for operation in operations.into_iter().flatten() {
                operation.responses.responses.insert("401".into(), response.clone().into());
            }
        }
    }
}

/// The OpenAPI document of this API.
#[utoipa::path(get, path = "/v1/openapi.json", operation_id = "openapi",
    responses((status = 200, content_type = "application/json", body = Object, description = "an OpenAPI 3.1 document")))]
pub async fn document() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
