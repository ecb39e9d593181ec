# Tray rotation against a wall (paper section VII-F, Fig. 11, appendix X-B): the tray starts
# balanced on the palm, turned about 45 degrees about z and offset toward the wall (0.3 m to the
# side); one fixed target, q_lcs,des = [0.55, 0, 0.469, 1, 0, 0, 0, 0.55, 0, 0.485]. C3 uses
# Table IV (../params/c3_wall.yaml), the OSC the authors' gains. The task judges the yaw (within
# 10 degrees) as well as the position; the orientation error becomes C3's angular-velocity
# target (appendix X-B). Ground truth judges the tray at rest on the palm at the target.
#
# Run:  cargo run --release -- launch graphs/wall.yaml
#       (the -45 degree case: --set sim.tray_orientation_wxyz=[1,0,0,0] --set sim.tray_yaw_deg=-44.67)
name: tray-wall
clock: lockstep
loops:
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us, rt_priority: 80 }
operators:
  sim:
    kind: sim
    params: { scene: ../models/scenes/tray_wall.yaml, camera: { rate_hz: 10.0, latency_s: 0.03 } }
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
    params:
      targets: [{ tray: [0.55, 0.0, 0.485], ee: [0.55, 0.0, 0.469], idle_s: 0.0, yaw_deg: 0.0 }]
      time_limit_s: 30.0
      # Stop if the EE leaves C3's EE box (params/c3_wall.yaml) grown by 5 cm.
      ee_workspace: { min: [0.35, -0.30, 0.30], max: [0.80, 0.30, 0.60] }
    inputs: { state: state/lcs_state }
  c3:
    kind: c3
    params: { file: ../params/c3_wall.yaml, object_scene: ../models/scenes/tray_wall.yaml, latency_ms: 25 }
    inputs: { state: state/lcs_state, target: task/target }
  trajectory:
    kind: trajectory
    # Plans are checked at the door: every knot's EE inside C3's workspace limits
    # (params/c3_wall.yaml) plus 10 cm (C3 leaves the horizon's last knot
    # free, and a replan after a hold puts it up to 5.3 cm past x_min), and forces within 50 N.
    params: { ee_box: { min: [0.35, -0.30, 0.30], max: [0.80, 0.30, 0.60] } }
    loop: control
    inputs: { plan: c3/plan, state: state/lcs_state }
  osc:
    kind: osc
    loop: control
    params: { urdf: ../models/panda_with_disk.urdf }
    inputs: { joint_state: franka/joint_state, setpoint: trajectory/setpoint }
  report:
    kind: report
    params: { verdict: { rest_on: palm } }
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
