//! Camera renderer (owned by the pose-estimation helper).
