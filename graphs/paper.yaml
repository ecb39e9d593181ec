# The paper's own configuration of the tray retrieval (Yang & Posa, section VII), as faithfully
# as this stack allows, for side-by-side results with ../graph.yaml (our best configuration):
#  - C3: Table III exactly (../params/c3_tray.yaml): the exact MIQP projection, tray velocity
#    zeroed in C3's initial state as the authors' code, EE x limit 0.4, tray velocity weight 5;
#  - OSC: the authors' gains for every target (Kp 200, Kd 20 on x, y, z; no gain schedule), no
#    torque-rate bound in its QP;
#  - trajectory: the authors' first-order hold between plan knots (linear positions, their slope,
#    the planned velocities' finite difference as acceleration), and C3's u passed to the OSC as
#    the EE force unchanged (C3's u includes holding the 0.37 kg disk, which the OSC's model
#    carries too: the palm pushes 3.6 N harder than planned, as on the authors' robot);
#  - task: Table I, no palm gate, no retries (plus the authors' EE abort and a release after T3);
#  - sensing: AprilTags on camera images at 10 Hz (the paper's TagSLAM motion capture), 50 ms late;
#  - C3's solve time modelled as 25 ms (the paper: a new plan at 30-60 Hz).
# Its results are reported whatever they are (README, `palmflow experiment paper`).
#
# Run:  cargo run --release -- launch graphs/paper.yaml
name: tray-retrieval-paper
clock: lockstep
loops:
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us, rt_priority: 80 }
operators:
  sim:
    kind: sim
    params: { scene: ../models/scenes/tray_supports.yaml, camera: { rate_hz: 10.0, latency_s: 0.03 } }
    inputs: { torque: franka/torque_cmd, task: task/status }
  pose:
    kind: pose_estimation
    params: { latency_ms: 20 }   # + the camera's 30 ms (sim.camera.latency_s): 50 ms late
    inputs: { image: sim/image }
  state:
    kind: state_estimation
    loop: control
    params: { urdf: ../models/panda_with_disk.urdf }
    inputs: { joint_state: franka/joint_state, tray_pose: pose/tray_pose }
  task:
    kind: task
    loop: control
    # Table I. Two steps the paper's runs had or needed around it: the authors' EE abort (their
    # EE box, Table III, grown by 5 cm), and after T3 the palm lets go (C3 plans a free EE
    # motion down and back) so the ground truth can judge the tray at rest on the supports.
    params:
      ee_workspace: { min: [0.30, -0.20, 0.25], max: [0.70, 0.20, 0.80] }
      release: { ee: [0.55, 0.0, 0.43] }
    inputs: { state: state/lcs_state }
  c3:
    kind: c3
    params: { file: ../params/c3_tray.yaml, object_scene: ../models/scenes/tray_supports.yaml, latency_ms: 25 }
    inputs: { state: state/lcs_state, target: task/target }
  trajectory:
    kind: trajectory
    # Plans are checked at the door: every knot's EE inside C3's workspace limits
    # (params/c3_tray.yaml) plus 10 cm (C3 leaves the horizon's last knot
    # free, and a replan after a hold puts it up to 5.3 cm past x_min), and forces within 50 N.
    params:
      ee_box: { min: [0.30, -0.20, 0.25], max: [0.70, 0.20, 0.80] }
      interpolation: first_order_hold
      start: plan
      ee_weight_n: [0.0, 0.0, 0.0]
    loop: control
    inputs: { plan: c3/plan, state: state/lcs_state }
  osc:
    kind: osc
    loop: control
    # The authors' OSC has no torque-rate bound (libfranka's rate limiter, here franka_io,
    # clamps each joint instead).
    params: { urdf: ../models/panda_with_disk.urdf, controller: { torque_step_limit_nm: null } }
    inputs: { joint_state: franka/joint_state, setpoint: trajectory/setpoint }
  report:
    kind: report
    inputs:
      status: task/status
      target: task/target
      c3: c3/diagnostics
      franka: franka/status
      truth: sim/ground_truth
      state: state/lcs_state
  franka:
    kind: franka_io
    loop: control
    params: { backend: sim }
    inputs: { robot_state: sim/joint_state, torque: osc/torque }
