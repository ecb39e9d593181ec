//! MCAP recording with JSON messages and a JSON schema per type (Foxglove plots any field).
//!
//! [`McapSink`] writes samples to the file as they come (chunked: memory stays bounded however
//! long the recording). [`Recorder`] records every stream a process publishes: each output port
//! pushes its samples into a recorder queue (the publishing thread, e.g. the 1 kHz loop, copies the
//! value into a recycled slot: no encoding, no allocation after warm-up, no waiting), and a writer
//! thread drains the queues every 20 ms and turns the samples into JSON.
//! - Realtime graphs: the batches go to the file as they come. A queue that overflows (the writer
//!   fell more than [`REALTIME_QUEUE`] samples behind) drops its oldest samples; the drops are
//!   counted and reported.
//! - Lockstep graphs: the samples are kept and written sorted by (time, topic, seq) at the end, so
//!   a deterministic run gives a byte-identical file. Their queues never drop.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::edge::{Edge, Erased};
use crate::edge::{InSlot, SampleMeta};

/// Samples a realtime stream's recorder queue holds before it drops the oldest (4 s at 1 kHz).
pub const REALTIME_QUEUE: usize = 4096;

/// How often the writer thread drains the queues.
const DRAIN_PERIOD: Duration = Duration::from_millis(20);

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

/// JSON schema of a message type by name.
pub type Schemas = Box<dyn Fn(&str) -> Option<serde_json::Value> + Send>;

/// An MCAP file being written: schemas and channels are added as types and topics first appear.
pub struct McapSink {
    path: PathBuf,
    w: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    schemas: Schemas,
    schema_ids: HashMap<String, u16>,
    channel_ids: HashMap<String, u16>,
    written: u64,
}

impl McapSink {
    /// Creates (truncates) the file.
    pub fn create(path: &Path, schemas: Schemas) -> Result<McapSink, RecordError> {
        let err = |e: &dyn std::fmt::Display| RecordError { path: path.display().to_string(), reason: e.to_string() };
        let file = std::fs::File::create(path).map_err(|e| err(&e))?;
        let w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(|e| err(&e))?;
        Ok(McapSink {
            path: path.to_path_buf(),
            w,
            schemas,
            schema_ids: HashMap::new(),
            channel_ids: HashMap::new(),
            written: 0,
        })
    }

    fn err(&self, e: &dyn std::fmt::Display) -> RecordError {
        RecordError { path: self.path.display().to_string(), reason: e.to_string() }
    }

    /// Appends one sample.
    pub fn write(&mut self, s: &Recorded) -> Result<(), RecordError> {
        if !self.schema_ids.contains_key(&s.type_name) {
            let schema = (self.schemas)(&s.type_name).unwrap_or(serde_json::json!({ "type": "object" }));
            let id = self
                .w
                .add_schema(&s.type_name, "jsonschema", schema.to_string().as_bytes())
                .map_err(|e| self.err(&e))?;
            self.schema_ids.insert(s.type_name.clone(), id);
        }
        if !self.channel_ids.contains_key(&s.topic) {
            let mut meta = BTreeMap::new();
            meta.insert("palmflow_type".to_string(), s.type_name.clone());
            let id =
                self.w.add_channel(self.schema_ids[&s.type_name], &s.topic, "json", &meta).map_err(|e| self.err(&e))?;
            self.channel_ids.insert(s.topic.clone(), id);
        }
        let header = mcap::records::MessageHeader {
            channel_id: self.channel_ids[&s.topic],
            sequence: s.seq as u32,
            log_time: s.log_time_ns,
            publish_time: s.log_time_ns,
        };
        self.w.write_to_known_channel(&header, &s.json).map_err(|e| self.err(&e))?;
        self.written += 1;
        Ok(())
    }

    /// Writes the summary and index, closes the file; returns the number of samples written.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.w.finish().map_err(|e| self.err(&e))?;
        Ok(self.written)
    }
}

/// What a process recorded (`recording` in the run summary).
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordingSummary {
    /// The MCAP file.
    pub file: String,
    /// Samples written.
    pub samples: u64,
    /// Samples dropped because the writer fell behind (realtime only), by stream.
    pub dropped: BTreeMap<String, u64>,
}

struct RecStream {
    topic: String,
    type_name: &'static str,
    erased: Erased,
    queue: Arc<dyn Edge>,
}

/// The recorder of one process's published streams (see the module docs).
pub(crate) struct Recorder {
    path: PathBuf,
    lockstep: bool,
    streams: Vec<RecStream>,
}

impl Recorder {
    pub(crate) fn new(path: PathBuf, lockstep: bool) -> Recorder {
        Recorder { path, lockstep, streams: Vec::new() }
    }

    /// A queue for stream `topic`, which its output port pushes every sample into.
    pub(crate) fn add(&mut self, topic: &str, type_name: &'static str, erased: Erased) -> Arc<dyn Edge> {
        let queue = (erased.new_edge)(if self.lockstep { usize::MAX } else { REALTIME_QUEUE });
        self.streams.push(RecStream { topic: topic.to_owned(), type_name, erased, queue: queue.clone() });
        queue
    }

    /// Creates the file and starts the writer thread.
    pub(crate) fn start(self, schemas: Schemas) -> Result<RecordingHandle, RecordError> {
        let sink = McapSink::create(&self.path, schemas)?;
        let path = self.path.display().to_string();
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || self.write_until(sink, &s2))
            .map_err(|e| RecordError { path, reason: format!("cannot spawn the recorder thread: {e}") })?;
        Ok(RecordingHandle { stop, thread })
    }

    fn write_until(self, mut sink: McapSink, stop: &AtomicBool) -> Result<RecordingSummary, RecordError> {
        let mut slots: Vec<InSlot> = self
            .streams
            .iter()
            .map(|s| InSlot { value: (s.erased.new_value)(), meta: SampleMeta::default(), has: false, fresh: false })
            .collect();
        let mut kept = Vec::new();
        let mut batch = Vec::new();
        loop {
            // read the flag before draining: the last pass sees every sample pushed before it
            let stopping = stop.load(Ordering::Acquire);
            for (s, slot) in self.streams.iter().zip(slots.iter_mut()) {
                while s.queue.pull(u64::MAX, true, slot) {
                    batch.push(Recorded {
                        topic: s.topic.clone(),
                        type_name: s.type_name.to_owned(),
                        seq: slot.meta.seq,
                        log_time_ns: slot.meta.stamp_ns,
                        json: serde_json::to_vec(&(s.erased.to_json)(&*slot.value)).unwrap_or_default(),
                    });
                }
            }
            if self.lockstep {
                kept.append(&mut batch);
            } else {
                batch.sort_by(|a, b| (a.log_time_ns, &a.topic, a.seq).cmp(&(b.log_time_ns, &b.topic, b.seq)));
                for r in batch.drain(..) {
                    sink.write(&r)?;
                }
            }
            if stopping {
                break;
            }
            std::thread::park_timeout(DRAIN_PERIOD);
        }
        kept.sort_by(|a, b| (a.log_time_ns, &a.topic, a.seq).cmp(&(b.log_time_ns, &b.topic, b.seq)));
        for r in &kept {
            sink.write(r)?;
        }
        let dropped =
            self.streams.iter().map(|s| (s.topic.clone(), s.queue.overflowed())).filter(|(_, n)| *n > 0).collect();
        Ok(RecordingSummary { file: self.path.display().to_string(), samples: sink.finish()?, dropped })
    }
}

/// The running writer thread of a [`Recorder`].
pub(crate) struct RecordingHandle {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Result<RecordingSummary, RecordError>>,
}

impl RecordingHandle {
    /// Writes what is left (call after every publisher has stopped) and closes the file.
    pub(crate) fn finish(self) -> Result<RecordingSummary, RecordError> {
        self.stop.store(true, Ordering::Release);
        self.thread.thread().unpark();
        self.thread
            .join()
            .unwrap_or_else(|_| Err(RecordError { path: String::new(), reason: "the recorder thread panicked".into() }))
    }
}
