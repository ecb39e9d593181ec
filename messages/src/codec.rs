//! Wire codec: a small header (type name, schema hash, sequence number, stamp) followed by the
//! bincode 2 (serde, fixed-width integers, little endian) encoding of the message.
//!
//! Decoding never panics and never allocates more than [`MAX_PAYLOAD`] bytes for a malformed
//! payload; every failure is a [`CodecError`] saying what was expected and what was found.

use bincode::config::{self, Configuration, Fixint, Limit, LittleEndian};

use crate::{Message, schema_hash};

/// Magic bytes that start every palmflow sample.
pub const MAGIC: [u8; 2] = *b"PF";
/// Header format version.
pub const VERSION: u8 = 1;
/// Largest payload accepted by [`decode`] (bytes): bounds allocations made for garbage input.
pub const MAX_PAYLOAD: usize = 64 << 20;

type Cfg = Configuration<LittleEndian, Fixint, Limit<MAX_PAYLOAD>>;

const fn cfg() -> Cfg {
    config::standard().with_little_endian().with_fixed_int_encoding().with_limit::<MAX_PAYLOAD>()
}

/// Per-sample metadata carried in the header (not part of the message struct).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WireMeta {
    /// Publication counter of the stream (0, 1, 2, ...): a receiver detects gaps with it.
    pub seq: u64,
    /// Time at which the sample becomes visible to readers, ns (sim time in lockstep graphs).
    pub stamp_ns: u64,
}

/// A decoded header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WireHeader<'a> {
    /// [`Message::NAME`] of the payload.
    pub type_name: &'a str,
    /// Schema hash of the payload type.
    pub schema_hash: u64,
    /// Sequence number and stamp.
    pub meta: WireMeta,
}

/// Why a sample could not be encoded or decoded.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CodecError {
    /// Shorter than a header.
    #[error("sample truncated: expected at least {expected} bytes, found {found}")]
    Truncated { expected: usize, found: usize },
    /// Does not start with `PF`.
    #[error("not a palmflow sample: expected magic 'PF' and version {VERSION}, found {found:02x?}")]
    BadMagic { found: [u8; 3] },
    /// Type name is not UTF-8.
    #[error("sample type name is not UTF-8")]
    BadName,
    /// Name differs from the expected type.
    #[error("type mismatch: expected {expected}, found {found}")]
    TypeMismatch { expected: String, found: String },
    /// Same name, different schema (the sender was built from other sources).
    #[error(
        "schema mismatch for {name}: expected hash {expected:016x}, found {found:016x}; rebuild both ends from the same messages crate"
    )]
    SchemaMismatch { name: String, expected: u64, found: u64 },
    /// Payload does not decode as the type.
    #[error("payload of {name} does not decode: {reason}")]
    Payload { name: String, reason: String },
    /// Payload decoded but bytes are left over.
    #[error("payload of {name} has {extra} trailing bytes")]
    Trailing { name: String, extra: usize },
    /// Encoding failed.
    #[error("cannot encode {name}: {reason}")]
    Encode { name: String, reason: String },
    /// JSON conversion failed.
    #[error("cannot convert to JSON: {0}")]
    Json(String),
}

/// Appends the header and the encoding of `msg` to `out` (which is not cleared).
///
/// Allocation-free once `out` has enough capacity.
pub fn encode<M: Message>(msg: &M, meta: WireMeta, out: &mut Vec<u8>) -> Result<(), CodecError> {
    let name = M::NAME.as_bytes();
    debug_assert!(name.len() <= u8::MAX as usize, "message name too long");
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(name.len() as u8);
    out.extend_from_slice(name);
    out.extend_from_slice(&schema_hash::<M>().to_le_bytes());
    out.extend_from_slice(&meta.seq.to_le_bytes());
    out.extend_from_slice(&meta.stamp_ns.to_le_bytes());
    bincode::serde::encode_into_std_write(msg, out, cfg())
        .map_err(|e| CodecError::Encode { name: M::NAME.into(), reason: e.to_string() })?;
    Ok(())
}

/// Splits a sample into its header and payload, checking magic and version.
pub fn decode_header(bytes: &[u8]) -> Result<(WireHeader<'_>, &[u8]), CodecError> {
    if bytes.len() < 4 {
        return Err(CodecError::Truncated { expected: 4, found: bytes.len() });
    }
    if bytes[0..2] != MAGIC || bytes[2] != VERSION {
        return Err(CodecError::BadMagic { found: [bytes[0], bytes[1], bytes[2]] });
    }
    let name_len = bytes[3] as usize;
    let fixed = 4 + name_len + 24;
    if bytes.len() < fixed {
        return Err(CodecError::Truncated { expected: fixed, found: bytes.len() });
    }
    let type_name = std::str::from_utf8(&bytes[4..4 + name_len]).map_err(|_| CodecError::BadName)?;
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let o = 4 + name_len;
    let header = WireHeader {
        type_name,
        schema_hash: u64_at(o),
        meta: WireMeta { seq: u64_at(o + 8), stamp_ns: u64_at(o + 16) },
    };
    Ok((header, &bytes[fixed..]))
}

/// Decodes a sample of type `M`, rejecting another type name or schema hash.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<(WireMeta, M), CodecError> {
    let (header, payload) = decode_header(bytes)?;
    if header.type_name != M::NAME {
        return Err(CodecError::TypeMismatch { expected: M::NAME.into(), found: header.type_name.into() });
    }
    let expected = schema_hash::<M>();
    if header.schema_hash != expected {
        return Err(CodecError::SchemaMismatch { name: M::NAME.into(), expected, found: header.schema_hash });
    }
    let (msg, used): (M, usize) = bincode::serde::decode_from_slice(payload, cfg())
        .map_err(|e| CodecError::Payload { name: M::NAME.into(), reason: e.to_string() })?;
    if used != payload.len() {
        return Err(CodecError::Trailing { name: M::NAME.into(), extra: payload.len() - used });
    }
    Ok((header.meta, msg))
}
