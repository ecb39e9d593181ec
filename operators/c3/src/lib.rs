//! palmflow-c3 (under construction)
