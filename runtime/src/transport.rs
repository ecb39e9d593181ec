//! Zenoh transport.
