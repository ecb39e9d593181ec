//! palmflow-pose-estimation (under construction)
