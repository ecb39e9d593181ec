//! MCAP recording with JSON messages and a JSON schema per type (Foxglove plots any field).

use std::any::Any;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Mutex;

use crate::exec::{Erased, Tap};
use crate::operator::SampleMeta;

/// MCAP writing failed.
#[derive(Debug, thiserror::Error)]
#[error("cannot write MCAP file {path}: {reason}")]
pub struct RecordError {
    /// File.
    pub path: String,
    /// Why.
    pub reason: String,
}

/// One recorded sample.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// Stream key.
    pub topic: String,
    /// Message type name.
    pub type_name: String,
    /// Stream sequence number.
    pub seq: u64,
    /// Log time, ns (the sample's visible time: sim time in lockstep graphs).
    pub log_time_ns: u64,
    /// JSON text.
    pub json: Vec<u8>,
}

/// Writes samples to an MCAP file; `schemas` maps type names to JSON schemas.
pub fn write_mcap(
    path: &Path,
    samples: &[Recorded],
    schemas: &dyn Fn(&str) -> Option<serde_json::Value>,
) -> Result<(), RecordError> {
    let err = |e: &dyn std::fmt::Display| RecordError { path: path.display().to_string(), reason: e.to_string() };
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(|e| err(&e))?;
    let mut schema_ids: HashMap<String, u16> = HashMap::new();
    let mut channel_ids: HashMap<String, u16> = HashMap::new();
    // channels in order of first appearance (deterministic for a deterministic sample list)
    for s in samples {
        if !schema_ids.contains_key(&s.type_name) {
            let schema = schemas(&s.type_name).unwrap_or(serde_json::json!({ "type": "object" }));
            let id = w.add_schema(&s.type_name, "jsonschema", schema.to_string().as_bytes()).map_err(|e| err(&e))?;
            schema_ids.insert(s.type_name.clone(), id);
        }
        if !channel_ids.contains_key(&s.topic) {
            let mut meta = BTreeMap::new();
            meta.insert("palmflow_type".to_string(), s.type_name.clone());
            let id = w.add_channel(schema_ids[&s.type_name], &s.topic, "json", &meta).map_err(|e| err(&e))?;
            channel_ids.insert(s.topic.clone(), id);
        }
        let header = mcap::records::MessageHeader {
            channel_id: channel_ids[&s.topic],
            sequence: s.seq as u32,
            log_time: s.log_time_ns,
            publish_time: s.log_time_ns,
        };
        w.write_to_known_channel(&header, &s.json).map_err(|e| err(&e))?;
    }
    w.finish().map_err(|e| err(&e))?;
    Ok(())
}

/// In-process recorder of every published sample (`launch --record`). Samples are sorted by
/// (time, topic, seq) when written, so a deterministic run gives a byte-identical file.
#[derive(Default)]
pub(crate) struct MemoryRecorder {
    pub(crate) samples: Mutex<Vec<Recorded>>,
    pub(crate) types: Mutex<HashMap<String, &'static str>>,
}

impl Tap for MemoryRecorder {
    fn record(&self, stream: &str, meta: SampleMeta, value: &dyn Any, erased: &Erased) {
        let json = serde_json::to_vec(&(erased.to_json)(value)).unwrap_or_default();
        let type_name = self.types.lock().unwrap_or_else(|e| e.into_inner()).get(stream).copied().unwrap_or("");
        self.samples.lock().unwrap_or_else(|e| e.into_inner()).push(Recorded {
            topic: stream.to_owned(),
            type_name: type_name.to_owned(),
            seq: meta.seq,
            log_time_ns: meta.stamp_ns,
            json,
        });
    }
}
