//! `palmflow`: the command line. The runtime's commands (`launch`, `check`, `graph`, `list`,
//! `echo`, `hz`, `record`, `bench`) with every operator kind of the project registered, plus
//! `palmflow model eval` and `palmflow experiment` (the paper's experiments, judged by ground truth).

use std::process::ExitCode;

mod experiment;
mod model_cmd;

/// Every operator kind of palmflow, by the name graph files use in `kind:`.
fn registry() -> palmflow_runtime::Registry {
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

fn main() -> ExitCode {
    let extra = |args: &[String]| model_cmd::dispatch(args).or_else(|| experiment::dispatch(args));
    palmflow_runtime::cli::main_with(registry(), Some(&extra))
}
