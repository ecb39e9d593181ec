//! palmflow-sim (under construction)
