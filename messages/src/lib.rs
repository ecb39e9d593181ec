//! palmflow-messages (under construction)
