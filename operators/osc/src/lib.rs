//! palmflow-osc (under construction)
