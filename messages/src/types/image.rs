use crate::impl_message;

/// A mono8 camera image, row-major, `width * height` bytes.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct Image {
    /// Capture time, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixels, row-major, one byte each.
    pub data: Vec<u8>,
}
impl_message!(Image, "palmflow/Image/1", seq);
