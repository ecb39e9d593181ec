//! Monitoring commands: list, echo, hz, record.
