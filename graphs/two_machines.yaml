# Tray retrieval (Yang & Posa, section VII): slide the tray off the supports onto the palm, lift
# it, slide it back. Simulated, one machine, deterministic (lockstep clock: the simulator owns
# time; C3's and the pose detection's computation delays are modelled in sim time, the camera's
# delivery delay is the simulator's in either clock).
#
#   sim --image (30 Hz)--> pose --tray_pose--> state --lcs_state--> c3 --plan--> trajectory --> osc --> franka --> sim
#                                        \--> task --target--> c3;  task --status--> osc (gain schedule), sim (stop)
#
# The same task split over two machines: the 1 kHz loop, the simulator, the estimators and the
# task sequencer (whose progress schedules the OSC gains) on `robot`, the MPC (C3) on `mpc`.
# Only `machine:` lines differ from
# ../graph.yaml. Each machine runs its share:
#
#   robot$ palmflow launch graphs/two_machines.yaml --machine robot
#   mpc$   palmflow launch graphs/two_machines.yaml --machine mpc
#
# The Zenoh configs name the endpoints (robot listens on tcp/0.0.0.0:7447, mpc connects to it);
# edit `connect` in deploy/zenoh/mpc.json5 to the robot machine's address, or override on the
# command line with --listen / --connect. The lockstep clock still holds across machines: the
# simulator waits for plans that are due, so the run is as deterministic as on one machine.
name: tray-retrieval
clock: lockstep
lease: 2s
machines:
  robot: { zenoh: ../deploy/zenoh/robot.json5 }
  mpc: { zenoh: ../deploy/zenoh/mpc.json5 }
loops:
  # The 1 kHz control loop (state estimation, task sequencer, trajectory, OSC, Franka I/O): one
  # thread, every joint state, in dependency order, at SCHED_FIFO priority 80 where the OS
  # allows it (a warning says how to allow it otherwise).
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us, rt_priority: 80 }
operators:
  sim:
    machine: robot
    kind: sim
    # Camera at 30 Hz (the sweep through this graph holds the tray in 2 of 10 runs at 30 Hz, 0 of
    # 10 at 10 Hz; the tray estimate's error p50 drops from 13.7 to 5.5 mm).
    params: { scene: ../models/scenes/tray_supports.yaml, camera: { rate_hz: 30.0, latency_s: 0.03 } }
    inputs: { torque: franka/torque_cmd, task: task/status }
  pose:
    machine: robot
    kind: pose_estimation
    # The pose's detection modelled as 20 ms (its p99 here; the camera delivers each frame
    # 30 ms after capture, sim.camera.latency_s: 50 ms from capture to pose, in either clock).
    params: { latency_ms: 20 }
    inputs: { image: sim/image }
  state:
    machine: robot
    kind: state_estimation
    loop: control
    params: { urdf: ../models/panda_with_disk.urdf }
    inputs: { joint_state: franka/joint_state, tray_pose: pose/tray_pose }
  task:
    machine: robot
    kind: task
    loop: control
    # Lift only with the palm under the tray (estimated centre within 6 cm of the palm's for
    # 0.1 s). If it is not there 0.3 s after the idle time, put the tray back on the supports and
    # drag it again (up to 2 retries; then PalmNotUnderTray, the tray left on the supports).
    # Table I's targets; the place (T3) counts only once the tray has stopped (< 5 cm/s). After
    # it the palm lets go (C3 plans a free EE motion down and back; see operators/task).
    params:
      targets:
        - { tray: [0.45, 0.0, 0.485], ee: [0.45, 0.0, 0.47], idle_s: 0.5 }
        - { tray: [0.45, 0.0, 0.60], ee: [0.45, 0.0, 0.585], idle_s: 3.0 }
        - { tray: [0.7, 0.0, 0.485], ee: [0.6, 0.0, 0.47], idle_s: 0.0, max_speed_mps: 0.05 }
      palm_gate: { retries: 2 }
      release: { ee: [0.55, 0.0, 0.43] }
      # Stop if the EE leaves C3's EE box grown by 5 cm (10 cm along x: the soft lateral gains
      # let the force carry the EE past C3's x limits, measured 0.297-0.650 against 0.35-0.60
      # over sweep seeds 1-30), as the paper's authors stopped theirs.
      ee_workspace: { min: [0.25, -0.15, 0.30], max: [0.70, 0.15, 0.75] }
    inputs: { state: state/lcs_state }
  c3:
    machine: mpc
    kind: c3
    # Table III with two tuned deviations (see the file). C3's delay modelled as 2 ms: the plan
    # age measured at the loop in real time (p50 2.1 ms, one process and split over two
    # network namespaces; C3+ solves in 0.9 ms p50). With 20 ms (C3 at 50 Hz, within the
    # paper's 30-60 Hz) 11 of sweep seeds 1-20 retry the drag and 18 succeed; with 2 ms none
    # retries and 20 succeed, as in real time (README, Experiments).
    params: { file: ../params/c3_tray_tuned.yaml, object_scene: ../models/scenes/tray_supports.yaml, latency_ms: 2 }
    inputs: { state: state/lcs_state, target: task/target }
  trajectory:
    machine: robot
    kind: trajectory
    # Plans are checked at the door: every knot's EE inside C3's workspace limits
    # (params/c3_tray_tuned.yaml) plus 10 cm (C3 leaves the horizon's last knot
    # free, and a replan after a hold puts it up to 5.3 cm past x_min), and forces within 50 N.
    params: { ee_box: { min: [0.25, -0.20, 0.25], max: [0.75, 0.20, 0.80] } }
    loop: control
    inputs: { plan: c3/plan, state: state/lcs_state }
  osc:
    machine: robot
    kind: osc
    loop: control
    # Soft lateral impedance so the palm can drag the tray (the authors' 200/20 on x, y cancels the
    # force feed-forward at the workspace edge); z keeps 200/20.
    params:
      urdf: ../models/panda_with_disk.urdf
      controller:
        position: { kp_per_s2: [20.0, 20.0, 200.0], kd_per_s: [8.944, 8.944, 20.0], weight: [1.0, 1.0, 1.0] }
      # From the first target on, the authors' gains (lateral Kp 200, Kd 20) re-centre the palm
      # under the tray before the lift; from the second on (the place) the soft gain along x
      # again, so the force feed-forward pushes the tray onto the supports, and the authors'
      # along y (see graph.yaml).
      schedule:
        - { after_target: 1, controller: {} }
        - { after_target: 2, controller: { position: { kp_per_s2: [20.0, 200.0, 200.0], kd_per_s: [8.944, 20.0, 20.0], weight: [1.0, 1.0, 1.0] } } }
    inputs: { joint_state: franka/joint_state, setpoint: trajectory/setpoint, task: task/status }
  report:
    machine: robot
    # At the end: the run summary (operators.report of the run folder's summary.json, or of
    # --summary-json FILE), one line on stderr, and report.html with the figures (fig8.svg,
    # c3_solve_times.svg, contact_forces.svg, estimation_error.svg) in the run folder.
    # A failed task makes the launch exit non-zero.
    kind: report
    inputs:
      status: task/status
      target: task/target
      c3: c3/diagnostics
      franka: franka/status
      truth: sim/ground_truth
      state: state/lcs_state
  franka:
    machine: robot
    kind: franka_io
    loop: control
    params: { backend: sim }
    inputs: { robot_state: sim/joint_state, torque: osc/torque }
