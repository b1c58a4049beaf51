//! Sweep bodies read within bounds: nesting depth, value count and string sizes are
//! checked while the YAML or JSON is parsed, and duplicate keys are refused by name.
//!
//! A YAML body is first walked as libyaml's event stream ([`yaml_events`]), stopping at
//! the first event past a bound: libyaml spends time proportional to the open flow
//! collections on every token, so a body nested 100,000 deep would otherwise cost
//! quadratic time in serde_yaml_ng's loader before its recursion limit refused it.
//! Every document (YAML or JSON) is then built into a JSON value by [`Node`], which
//! checks the same bounds with the field's path (for JSON, and for YAML aliases, which
//! expand) and refuses duplicate keys instead of letting the last one win.

use std::cell::{Cell, RefCell};
use std::fmt;

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};

use super::yaml_events::{EventKind, Events};
use super::{Format, SpecError};

/// Nesting deeper than this is refused (a sweep spec needs fewer than ten levels).
pub const MAX_DEPTH: usize = 32;
/// Values (scalars, sequences, mappings) one body may hold, YAML aliases expanded.
pub const MAX_VALUES: usize = 100_000;
/// The longest string value, bytes.
pub const MAX_STRING_BYTES: usize = 64 << 10;
/// The longest mapping key, bytes.
pub const MAX_KEY_BYTES: usize = 256;
/// YAML documents (sweeps) one body may hold.
pub const MAX_DOCUMENTS: usize = 100;

/// Every document of `body` as a JSON value, within the bounds above; empty YAML
/// documents are skipped. Errors are `malformed` (HTTP 400) and name the field where
/// one is at fault.
pub fn read_documents(body: &[u8], format: Format) -> Result<Vec<Value>, SpecError> {
    let budget = Budget { values_left: Cell::new(MAX_VALUES), failure: RefCell::new(None) };
    match format {
        Format::Json => {
            let mut deserializer = serde_json::Deserializer::from_slice(body);
            let value = budget.read(&mut deserializer, "JSON")?;
            deserializer.end().map_err(|err| malformed(format!("malformed JSON: {err}")))?;
            Ok(vec![value])
        }
        Format::Yaml => {
            scan_yaml(body)?;
            let mut documents = Vec::new();
            for document in serde_yaml_ng::Deserializer::from_slice(body) {
                let value = budget.read(document, "YAML")?;
                if !value.is_null() {
                    documents.push(value);
                }
            }
            Ok(documents)
        }
    }
}

/// Bounds a YAML body's nesting, values and documents on libyaml's events alone,
/// before anything is built; syntax errors are left to serde_yaml_ng to report.
fn scan_yaml(body: &[u8]) -> Result<(), SpecError> {
    let mut events = Events::new(body).ok_or_else(|| malformed("malformed YAML: the parser cannot start".into()))?;
    let (mut depth, mut values, mut documents) = (0usize, 0usize, 0usize);
    while let Some((kind, at)) = events.next_event() {
        let refused =
            |what: String| malformed(format!("malformed YAML: {what} at line {} column {}", at.line, at.column));
        match kind {
            EventKind::DocumentStart => documents += 1,
            EventKind::CollectionStart => {
                depth += 1;
                values += 1;
            }
            EventKind::CollectionEnd => depth = depth.saturating_sub(1),
            EventKind::Scalar(_) | EventKind::Alias => values += 1,
            EventKind::Other => {}
        }
        if MAX_DEPTH < depth {
            return Err(refused(format!("nested deeper than {MAX_DEPTH} levels")));
        }
        if MAX_VALUES < values {
            return Err(refused(format!("more than {MAX_VALUES} values")));
        }
        if MAX_DOCUMENTS < documents {
            return Err(refused(format!("more than {MAX_DOCUMENTS} documents")));
        }
    }
    Ok(())
}

fn malformed(message: String) -> SpecError {
    SpecError { field: None, message, malformed: true }
}

/// What is left to spend while reading one body, and the first bound it broke.
struct Budget {
    values_left: Cell<usize>,
    /// Set by [`Node`] when it refuses something, with the field; the deserializer's
    /// own error then only carries it out.
    failure: RefCell<Option<SpecError>>,
}

impl Budget {
    fn read<'de, D: de::Deserializer<'de>>(&self, deserializer: D, what: &str) -> Result<Value, SpecError> {
        let node = Node { budget: self, at: &Parent::Root, depth: 0 };
        node.deserialize(deserializer).map_err(|err| match self.failure.take() {
            Some(failure) => failure,
            None => malformed(format!("malformed {what}: {err}")),
        })
    }

    fn refuse<E: de::Error>(&self, at: &Parent<'_>, message: String) -> E {
        self.refuse_as(at, message, true)
    }

    /// A well-formed body holding a value no run may take (a 422, where `refuse` is a 400).
    fn refuse_value<E: de::Error>(&self, at: &Parent<'_>, message: String) -> E {
        self.refuse_as(at, message, false)
    }

    fn refuse_as<E: de::Error>(&self, at: &Parent<'_>, message: String, malformed: bool) -> E {
        let error = E::custom(&message);
        let field = at.path();
        self.failure.replace(Some(SpecError { field: (!field.is_empty()).then_some(field), message, malformed }));
        error
    }

    fn spend<E: de::Error>(&self, at: &Parent<'_>) -> Result<(), E> {
        match self.values_left.get().checked_sub(1) {
            Some(left) => {
                self.values_left.set(left);
                Ok(())
            }
            None => Err(self.refuse(at, format!("the body holds more than {MAX_VALUES} values"))),
        }
    }
}

/// Where a value sits, for naming it in errors (`base.model.preset`, `seeds.2`).
enum Parent<'a> {
    Root,
    Key(&'a Parent<'a>, &'a str),
    Index(&'a Parent<'a>, usize),
}

impl Parent<'_> {
    /// The dotted path, as serde_path_to_error writes it; keys are cut to 64 bytes (`…`).
    fn path(&self) -> String {
        let mut parts = Vec::new();
        let mut node = self;
        loop {
            match node {
                Parent::Root => break,
                Parent::Key(parent, key) => {
                    parts.push(match key.len() <= 64 {
                        true => key.to_string(),
                        false => format!("{}…", crate::quote::cut(key, 64)),
                    });
                    node = parent;
                }
                Parent::Index(parent, index) => {
                    parts.push(index.to_string());
                    node = parent;
                }
            }
        }
        parts.reverse();
        parts.join(".")
    }
}

/// Builds one value within the budget (a `serde_json::Value` visitor that checks
/// as it goes).
struct Node<'b, 'p> {
    budget: &'b Budget,
    at: &'p Parent<'p>,
    depth: usize,
}

impl<'de> DeserializeSeed<'de> for Node<'_, '_> {
    type Value = Value;

    fn deserialize<D: de::Deserializer<'de>>(self, deserializer: D) -> Result<Value, D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl Node<'_, '_> {
    fn scalar<E: de::Error>(&self, value: Value) -> Result<Value, E> {
        self.budget.spend(self.at)?;
        Ok(value)
    }

    fn open<E: de::Error>(&self) -> Result<(), E> {
        self.budget.spend(self.at)?;
        match self.depth < MAX_DEPTH {
            true => Ok(()),
            false => Err(self.budget.refuse(self.at, format!("nested deeper than {MAX_DEPTH} levels"))),
        }
    }
}

impl<'de> Visitor<'de> for Node<'_, '_> {
    type Value = Value;

    fn expecting(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter.write_str("a JSON-like value")
    }

    fn visit_bool<E: de::Error>(self, value: bool) -> Result<Value, E> {
        self.scalar(Value::Bool(value))
    }

    fn visit_i64<E: de::Error>(self, value: i64) -> Result<Value, E> {
        self.scalar(Value::from(value))
    }

    fn visit_u64<E: de::Error>(self, value: u64) -> Result<Value, E> {
        self.scalar(Value::from(value))
    }

    fn visit_f64<E: de::Error>(self, value: f64) -> Result<Value, E> {
        match serde_json::Number::from_f64(value) {
            Some(number) => self.scalar(Value::Number(number)),
            None => Err(self.budget.refuse(self.at, format!("{value} is not a finite number"))),
        }
    }

    fn visit_str<E: de::Error>(self, value: &str) -> Result<Value, E> {
        if MAX_STRING_BYTES < value.len() {
            let message = format!("a string of {} bytes, over the limit of {MAX_STRING_BYTES}", value.len());
            return Err(self.budget.refuse(self.at, message));
        }
        // Control characters (ESC, BEL, newlines) would reach terminals through the
        // stored config and the errors that quote it.
        if let Some(control) = value.chars().find(|ch| ch.is_control()) {
            let message = format!("must not hold control characters (found {})", control.escape_unicode());
            return Err(self.budget.refuse_value(self.at, message));
        }
        self.scalar(Value::String(value.to_owned()))
    }

    fn visit_unit<E: de::Error>(self) -> Result<Value, E> {
        self.scalar(Value::Null)
    }

    fn visit_none<E: de::Error>(self) -> Result<Value, E> {
        self.scalar(Value::Null)
    }

    fn visit_some<D: de::Deserializer<'de>>(self, deserializer: D) -> Result<Value, D::Error> {
        deserializer.deserialize_any(self)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        self.open()?;
        let mut values = Vec::new();
        loop {
            let at = Parent::Index(self.at, values.len());
            match seq.next_element_seed(Node { budget: self.budget, at: &at, depth: self.depth + 1 })? {
                Some(value) => values.push(value),
                None => return Ok(Value::Array(values)),
            }
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        self.open()?;
        let mut object = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            let at = Parent::Key(self.at, &key);
            if MAX_KEY_BYTES < key.len() {
                return Err(self
                    .budget
                    .refuse(&at, format!("a key of {} bytes, over the limit of {MAX_KEY_BYTES}", key.len())));
            }
            if object.contains_key(&key) {
                let shown = crate::quote::prefix(&key, 64);
                return Err(self.budget.refuse(&at, format!("duplicate key `{shown}`")));
            }
            let value = map.next_value_seed(Node { budget: self.budget, at: &at, depth: self.depth + 1 })?;
            object.insert(key, value);
        }
        Ok(Value::Object(object))
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn check_refused(body: &str, format: Format, field: Option<&str>, needle: &str) {
        let err = read_documents(body.as_bytes(), format).unwrap_err();
        assert!(err.malformed, "{body}: {err:?}");
        assert_eq!(err.field.as_deref(), field, "{body}: {err:?}");
        assert!(err.message.contains(needle), "{body}: {err:?}");
    }

    #[test]
    fn documents_read_as_json_values() {
        let read = read_documents(b"a: [1, x]\n---\n---\nb: {c: .5}", Format::Yaml).unwrap();
        assert_eq!(read, vec![json!({ "a": [1, "x"] }), json!({ "b": { "c": 0.5 } })]);
        let read = read_documents(br#"{"a": [1, "x", null, true]}"#, Format::Json).unwrap();
        assert_eq!(read, vec![json!({ "a": [1, "x", null, true] })]);
    }

    #[test]
    fn bodies_past_a_bound_are_refused_naming_the_field() {
        let deep = |open: &str, close: &str| format!("grid: {{ x: {}{} }}", open.repeat(40), close.repeat(40));
        check_refused(&deep("[", "]"), Format::Yaml, None, "nested deeper than 32 levels at line 1");
        check_refused(&deep("{a: ", "}"), Format::Yaml, None, "nested deeper than 32 levels");
        let json = format!("{{\"grid\": {}{}}}", "[".repeat(40), "]".repeat(40));
        check_refused(&json, Format::Json, Some(&format!("grid{}", ".0".repeat(MAX_DEPTH - 1))), "nested");
        check_refused("a: 1\nb: 2\na: 3", Format::Yaml, Some("a"), "duplicate key `a`");
        check_refused("base: {x: 1, 'x': 2}", Format::Yaml, Some("base.x"), "duplicate key `x`");
        check_refused(r#"{"base": {"x": 1, "x": 2}}"#, Format::Json, Some("base.x"), "duplicate key `x`");
        let long = format!("name: {}", "n".repeat(MAX_STRING_BYTES + 1));
        check_refused(&long, Format::Yaml, Some("name"), "over the limit of 65536");
        let key = format!("base: {{ {}: 1 }}", "k".repeat(MAX_KEY_BYTES + 1));
        check_refused(&key, Format::Yaml, Some(&format!("base.{}…", "k".repeat(64))), "over the limit of 256");
        check_refused("seeds: [1, .nan]", Format::Yaml, Some("seeds.1"), "not a finite number");
        let many = format!("seeds: [{}]", vec!["1"; MAX_VALUES + 1].join(","));
        check_refused(&many, Format::Yaml, None, "more than 100000 values");
        let many = format!("{{\"seeds\": [{}]}}", vec!["1"; MAX_VALUES + 1].join(","));
        check_refused(&many, Format::Json, Some(&format!("seeds.{}", MAX_VALUES - 2)), "more than 100000 values");
    }

    /// ESC, BEL and the like would reach terminals through stored configs and the errors
    /// that quote them: a well-formed body holding one is refused as an invalid value.
    #[test]
    fn control_characters_in_strings_are_refused_naming_the_field() {
        let cases = [
            ("name: \"a\\e[31mb\"", Format::Yaml, "name", "\\u{1b}"),
            (r#"{"base": {"x": "bell\u0007"}}"#, Format::Json, "base.x", "\\u{7}"),
            ("base: { path: \"a\\tb\" }", Format::Yaml, "base.path", "\\u{9}"),
        ];
        for (body, format, field, found) in cases {
            let err = read_documents(body.as_bytes(), format).unwrap_err();
            assert!(!err.malformed, "{body}: {err:?}");
            assert_eq!(err.field.as_deref(), Some(field), "{body}: {err:?}");
            assert!(err.message.contains(&format!("must not hold control characters (found {found})")), "{err:?}");
        }
        assert!(read_documents("name: \"plain ünïcode\"".as_bytes(), Format::Yaml).is_ok());
    }

    #[test]
    fn aliases_count_every_value_they_expand_to() {
        let mut body = String::from("a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n");
        for level in 1..8 {
            let refs = vec![format!("*a{}", level - 1); 10].join(", ");
            body.push_str(&format!("a{level}: &a{level} [{refs}]\n"));
        }
        let err = read_documents(body.as_bytes(), Format::Yaml).unwrap_err();
        assert!(err.message.contains("more than 100000 values") || err.message.contains("repetition limit"), "{err:?}");
    }

    #[test]
    fn syntax_errors_are_reported_by_the_parser() {
        check_refused("a: [1, 2", Format::Yaml, None, "malformed YAML");
        check_refused("{\"a\": 1} x", Format::Json, None, "malformed JSON");
    }
}
