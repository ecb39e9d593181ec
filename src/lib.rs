//! palmflow's operator kinds, registered under the names graph files use in `kind:`. The
//! `palmflow` binary runs graphs with this registry; tests load graphs with it too.

/// Every operator kind of palmflow.
pub fn registry() -> palmflow_runtime::Registry {
    let mut r = palmflow_runtime::Registry::new();
    r.add::<palmflow_sim::operator::SimOp>("sim")
        .add::<palmflow_franka_io::operator::FrankaIoOp>("franka_io")
        .add::<palmflow_pose_estimation::operator::PoseOp>("pose_estimation")
        .add::<palmflow_state_estimation::operator::StateEstimationOp>("state_estimation")
        .add::<palmflow_task::operator::TaskOp>("task")
        .add::<palmflow_report::ReportOp>("report")
        .add::<palmflow_c3::operator::C3Op>("c3")
        .add::<palmflow_trajectory::operator::TrajectoryOp>("trajectory")
        .add::<palmflow_osc::operator::OscOp>("osc");
    r
}
