//! palmflow-trajectory (under construction)
