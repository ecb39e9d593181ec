//! palmflow-franka-io (under construction)
