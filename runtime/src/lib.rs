//! palmflow-runtime (under construction)
