//! palmflow-task (under construction)
