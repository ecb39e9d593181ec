//! palmflow-model (under construction)
