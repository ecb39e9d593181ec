//! Schema hashes derived from the JSON schema of a type.

use std::any::TypeId;
use std::collections::HashMap;
use std::sync::{OnceLock, RwLock};

use crate::Message;

/// JSON schema of `M` (schemars, draft 2020-12), with its `title` set to [`Message::NAME`].
pub fn schema_json<M: Message>() -> serde_json::Value {
    let schema = schemars::schema_for!(M);
    let mut value = schema.to_value();
    if let Some(obj) = value.as_object_mut() {
        obj.insert("title".into(), serde_json::Value::String(M::NAME.into()));
    }
    value
}

/// 64-bit FNV-1a hash of `M::NAME` and the structure of its JSON schema (field names, types,
/// array lengths, in order; `description` and `title` are ignored so doc edits do not change it).
///
/// Computed once per type and cached.
pub fn schema_hash<M: Message>() -> u64 {
    static CACHE: OnceLock<RwLock<HashMap<TypeId, u64>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| RwLock::new(HashMap::new()));
    if let Some(h) = cache.read().ok().and_then(|c| c.get(&TypeId::of::<M>()).copied()) {
        return h;
    }
    let mut value = schemars::schema_for!(M).to_value();
    strip_docs(&mut value);
    let mut text = String::from(M::NAME);
    text.push('|');
    canonical(&value, &mut text);
    let h = fnv1a64(text.as_bytes());
    if let Ok(mut c) = cache.write() {
        c.insert(TypeId::of::<M>(), h);
    }
    h
}

fn strip_docs(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(map) => {
            map.remove("description");
            map.remove("title");
            map.remove("$schema");
            for (_, child) in map.iter_mut() {
                strip_docs(child);
            }
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(strip_docs),
        _ => {}
    }
}

/// Canonical text of a JSON value: object keys sorted, so the hash does not depend on map order.
fn canonical(v: &serde_json::Value, out: &mut String) {
    match v {
        serde_json::Value::Object(map) => {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            out.push('{');
            for k in keys {
                out.push_str(k);
                out.push(':');
                canonical(&map[k], out);
                out.push(',');
            }
            out.push('}');
        }
        serde_json::Value::Array(items) => {
            out.push('[');
            for item in items {
                canonical(item, out);
                out.push(',');
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

/// FNV-1a, 64 bit.
pub(crate) const fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h
}
