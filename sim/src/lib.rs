//! palmflow-sim (under construction)

pub mod camera;
