//! palmflow-messages: the typed, versioned messages that flow between palmflow operators, and the
//! wire codec that carries them between processes.
//!
//! Every message type implements [`Message`]: a `serde` struct with a versioned name
//! ([`Message::NAME`], e.g. `palmflow/JointState/1`) and a schema hash ([`schema_hash`]) derived
//! from its JSON schema (field names and types; doc comments do not count). A sample on the wire is
//!
//! ```text
//! "PF" | version u8 | name_len u8 | name | schema_hash u64 | seq u64 | stamp_ns u64 | bincode payload
//! ```
//!
//! (little endian, [`codec`]), so a receiver rejects a payload whose name or hash differs from the
//! type it expects, and a monitor can decode any payload to JSON by looking its name up in
//! [`all_types`] ([`MessageType::decode_json`]).
//!
//! Adding a type: write one struct in its own module under `types/`, give it
//! `impl_message!(Type, "palmflow/Type/1")`, and add one line to [`all_types`].
//!
//! Most types are fixed size (arrays, no heap), so that copying a value between operators in one
//! process (`clone_from`) never allocates; the few with `Vec`s (plans, images) reuse their
//! capacity when cloned into a slot that already holds one.

pub mod codec;
mod schema;
mod types;

pub use codec::{CodecError, WireHeader, WireMeta, decode, decode_header, encode};
pub use schema::{schema_hash, schema_json};
pub use types::*;

use std::any::TypeId;

/// A message type: serde + JSON schema + a stable versioned name.
///
/// Implement it with [`impl_message!`]; `NAME` is `palmflow/<Type>/<version>` and must change
/// (bump the version) whenever the meaning of a field changes without its type changing.
pub trait Message:
    serde::Serialize
    + serde::de::DeserializeOwned
    + schemars::JsonSchema
    + Clone
    + Default
    + std::fmt::Debug
    + Send
    + Sync
    + 'static
{
    /// Versioned type name, e.g. `palmflow/JointState/1`.
    const NAME: &'static str;
    /// Sets the sample's sequence number, for a type that carries one (its `seq` field): the
    /// runtime numbers the samples of each stream 1, 2, ... as it publishes them, so operators
    /// keep no counters of their own.
    fn set_seq(&mut self, seq: u64) {
        let _ = seq;
    }
}

/// Implements [`Message`] for a type: `impl_message!(JointState, "palmflow/JointState/1", seq);`
/// (`seq`: the type has a `seq: u64` field the runtime fills in; leave it out for one without).
#[macro_export]
macro_rules! impl_message {
    ($ty:ty, $name:expr) => {
        impl $crate::Message for $ty {
            const NAME: &'static str = $name;
        }
    };
    ($ty:ty, $name:expr, seq) => {
        impl $crate::Message for $ty {
            const NAME: &'static str = $name;
            fn set_seq(&mut self, seq: u64) {
                self.seq = seq;
            }
        }
    };
}

/// Decodes a whole wire sample into its metadata and JSON.
pub type DecodeJsonFn = fn(&[u8]) -> Result<(WireMeta, serde_json::Value), CodecError>;

/// Type-erased description of a message type, for registries (monitors, recorders, runtime).
#[derive(Clone, Copy)]
pub struct MessageType {
    /// [`Message::NAME`].
    pub name: &'static str,
    /// `TypeId` of the Rust type.
    pub type_id: fn() -> TypeId,
    /// [`schema_hash`] of the type (cached after the first call).
    pub schema_hash: fn() -> u64,
    /// JSON schema (draft 2020-12) of the type, for MCAP/Foxglove.
    pub json_schema: fn() -> serde_json::Value,
    /// Decodes a whole wire sample (header + payload) of this type into JSON.
    pub decode_json: DecodeJsonFn,
}

impl std::fmt::Debug for MessageType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageType").field("name", &self.name).finish()
    }
}

impl MessageType {
    /// The descriptor of `M`.
    pub const fn of<M: Message>() -> MessageType {
        MessageType {
            name: M::NAME,
            type_id: TypeId::of::<M>,
            schema_hash: schema_hash::<M>,
            json_schema: schema_json::<M>,
            decode_json: decode_json::<M>,
        }
    }
}

fn decode_json<M: Message>(bytes: &[u8]) -> Result<(WireMeta, serde_json::Value), CodecError> {
    let (meta, msg) = decode::<M>(bytes)?;
    let value = serde_json::to_value(&msg).map_err(|e| CodecError::Json(e.to_string()))?;
    Ok((meta, value))
}

/// Every message type of the project. Add one line here per new type.
pub fn all_types() -> &'static [MessageType] {
    static ALL: &[MessageType] = &[
        MessageType::of::<JointState>(),
        MessageType::of::<JointTorque>(),
        MessageType::of::<LcsState>(),
        MessageType::of::<TrayPose>(),
        MessageType::of::<Target>(),
        MessageType::of::<C3Plan>(),
        MessageType::of::<EeSetpoint>(),
        MessageType::of::<Image>(),
        MessageType::of::<TaskStatus>(),
        MessageType::of::<LoopDiagnostics>(),
        MessageType::of::<SimGroundTruth>(),
        MessageType::of::<OscDiagnostics>(),
        MessageType::of::<FrankaStatus>(),
        MessageType::of::<C3Diagnostics>(),
    ];
    ALL
}

/// Looks a type up by [`Message::NAME`] in [`all_types`].
pub fn find_type(name: &str) -> Option<&'static MessageType> {
    all_types().iter().find(|t| t.name == name)
}
