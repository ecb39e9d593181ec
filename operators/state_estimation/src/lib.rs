//! palmflow-state-estimation (under construction)
