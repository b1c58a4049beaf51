//! The registry of job kinds, and the type-erased view the queue works with.
//!
//! Preparing a config deserializes it into the kind's typed config (unknown fields
//! are errors), runs the kind's checks and re-serializes it with every default
//! filled in and keys sorted: that canonical text is what runs are deduplicated on.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::sync::Arc;

use serde_json::Value;

use super::{ConfigError, JobContext, JobError, JobKind, JobOutput, Requires};

/// A config accepted by its kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The config with every default filled in.
    pub canonical: Value,
    /// `canonical` as compact JSON with sorted keys: with the kind's revision, the
    /// deduplication key.
    pub canonical_text: String,
    /// The kind's [`JobKind::REVISION`].
    pub revision: u32,
    /// What a run of it needs.
    pub requires: Requires,
    /// The artifacts of other runs (or files) it reads.
    pub inputs: Vec<super::ArtifactInput>,
    /// The directories it reads in place.
    pub paths: Vec<super::NamedPath>,
}

/// A job kind seen without its types, as the coordinator and the worker use it.
pub trait ErasedKind: Send + Sync {
    /// The registry name.
    fn name(&self) -> &'static str;
    /// One line for listings.
    fn description(&self) -> &'static str;
    /// Validates `config` and returns its canonical form.
    fn prepare(&self, config: &Value) -> Result<Prepared, ConfigError>;
    /// Runs a config that [`ErasedKind::prepare`] accepted, on the context's pool
    /// (the calling thread waits): a worker's `--threads` bounds all of the job's compute.
    fn run(&self, canonical: &Value, ctx: &JobContext) -> Result<JobOutput, JobError>;
}

struct Typed<K>(PhantomData<fn() -> K>);

impl<K: JobKind> Typed<K> {
    fn parse(config: &Value) -> Result<K::Config, ConfigError> {
        serde_path_to_error::deserialize(config).map_err(|err| {
            let path = err.path().to_string();
            let message = err.into_inner().to_string();
            match path.as_str() {
                // serde_path_to_error names the unknown field in the path, except at the root.
                "." | "" => match message.strip_prefix("unknown field `").and_then(|rest| rest.split('`').next()) {
                    Some(field) => ConfigError::field(field, message.clone()),
                    None => ConfigError::whole(message),
                },
                _ => ConfigError::field(path, message),
            }
        })
    }
}

impl<K: JobKind> ErasedKind for Typed<K> {
    fn name(&self) -> &'static str {
        K::NAME
    }

    fn description(&self) -> &'static str {
        K::DESCRIPTION
    }

    fn prepare(&self, config: &Value) -> Result<Prepared, ConfigError> {
        let typed = Self::parse(config)?;
        K::validate(&typed)?;
        let requires = K::requires(&typed);
        let inputs = K::inputs(&typed);
        let paths = K::paths(&typed);
        let canonical = serde_json::to_value(&typed)
            .map_err(|err| ConfigError::whole(format!("config does not serialize: {err}")))?;
        let canonical_text = canonical_text(&canonical);
        Ok(Prepared { canonical, canonical_text, revision: K::REVISION, requires, inputs, paths })
    }

    fn run(&self, canonical: &Value, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let typed = Self::parse(canonical).map_err(|err| JobError::Input(err.to_string()))?;
        // On the context's pool, so that every rayon call inside (burn-flex's and gemm's
        // kernels too) runs on the job's threads, never on rayon's global pool.
        ctx.pool().install(|| K::run(typed, ctx))
    }
}

/// Compact JSON with object keys sorted at every level, whatever order the
/// `Value` holds them in.
pub fn canonical_text(value: &Value) -> String {
    fn sorted(value: &Value) -> Value {
        match value {
            Value::Object(map) => {
                let ordered: BTreeMap<&String, Value> = map.iter().map(|(k, v)| (k, sorted(v))).collect();
                let mut out = serde_json::Map::new();
                for (key, value) in ordered {
                    out.insert(key.clone(), value);
                }
                Value::Object(out)
            }
            Value::Array(items) => Value::Array(items.iter().map(sorted).collect()),
            other => other.clone(),
        }
    }
    sorted(value).to_string()
}

/// The job kinds a process knows, by name.
#[derive(Clone, Default)]
pub struct Registry {
    kinds: BTreeMap<&'static str, Arc<dyn ErasedKind>>,
}

impl Registry {
    /// Adds a kind, replacing one of the same name.
    pub fn register<K: JobKind>(&mut self) {
        self.kinds.insert(K::NAME, Arc::new(Typed::<K>(PhantomData)));
    }

    /// The kind called `name`.
    pub fn get(&self, name: &str) -> Option<&dyn ErasedKind> {
        self.kinds.get(name).map(|kind| kind.as_ref())
    }

    /// Every kind, in name order.
    pub fn kinds(&self) -> impl Iterator<Item = &dyn ErasedKind> {
        self.kinds.values().map(|kind| kind.as_ref())
    }

    /// Every kind's name, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.kinds.keys().copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn check_err(config: Value, field: Option<&str>, needle: &str) {
        let registry = Registry::with_test_kinds();
        let err = registry.get("test.sleep").unwrap().prepare(&config).unwrap_err();
        assert_eq!(err.field.as_deref(), field, "{err}");
        assert!(err.message.contains(needle), "{err}");
    }

    #[test]
    fn unknown_fields_are_named() {
        check_err(json!({ "valu": 1.0 }), Some("valu"), "unknown field `valu`");
    }

    #[test]
    fn wrong_types_name_the_field() {
        check_err(json!({ "sleep_ms": "soon" }), Some("sleep_ms"), "invalid type");
    }

    #[test]
    fn canonical_form_fills_defaults_and_sorts_keys() {
        let registry = Registry::with_test_kinds();
        let kind = registry.get("test.sleep").unwrap();
        let a = kind.prepare(&json!({ "value": 2.0, "sleep_ms": 0 })).unwrap();
        let b = kind.prepare(&json!({ "sleep_ms": 0, "value": 2.0 })).unwrap();
        assert_eq!(a.canonical_text, b.canonical_text);
        assert!(a.canonical_text.starts_with("{\"artifact_bytes\":0,"), "{}", a.canonical_text);
    }

    /// Reports the rayon pool its `run` executes on.
    struct PoolProbe;

    impl JobKind for PoolProbe {
        const NAME: &'static str = "probe.pool";
        const DESCRIPTION: &'static str = "reports rayon's view from inside run";
        type Config = serde_json::Map<String, Value>;

        fn run(_config: Self::Config, _ctx: &JobContext) -> Result<JobOutput, JobError> {
            let mut output = JobOutput::default();
            let index = rayon::current_thread_index().map_or(-1.0, |i| i as f64);
            output.metrics.insert("thread_index".into(), index);
            output.metrics.insert("threads".into(), rayon::current_num_threads() as f64);
            Ok(output)
        }
    }

    #[test]
    fn a_kind_runs_on_its_contexts_pool_not_on_the_calling_thread() {
        let mut registry = Registry::default();
        registry.register::<PoolProbe>();
        let kind = registry.get("probe.pool").unwrap();
        for threads in [1, 3] {
            let ctx = JobContext::local_with_threads(0, threads);
            let output = kind.run(&json!({}), &ctx).unwrap();
            // The test thread is no pool's, so an index means the job ran on a pool thread,
            // and the count says whose: rayon's global pool has as many as the machine's cores.
            assert!(output.metrics["thread_index"] >= 0.0, "{output:?}");
            assert_eq!(output.metrics["threads"], threads as f64, "{output:?}");
        }
    }

    #[test]
    fn standard_registry_offers_no_test_kind() {
        assert!(Registry::standard().names().iter().all(|name| !name.starts_with("test.")));
    }
}
