# Tray retrieval (Yang & Posa, section VII): slide the tray off the supports onto the palm, lift
# it, slide it back. Simulated, one machine, deterministic (lockstep clock: the simulator owns
# time; C3's and the pose detection's computation delays are modelled in sim time, the camera's
# delivery delay is the simulator's in either clock).
#
#   sim --image (30 Hz)--> pose --tray_pose--> state --lcs_state--> c3 --plan--> trajectory --> osc
#                                        \--> task --target--> c3;  task --status--> osc (gain schedule), sim (stop)
#   sim --joint_state--> franka --joint_state--> state, osc;  osc --torque--> franka --torque_cmd--> sim
#   (franka is the robot boundary: only it talks to the robot, here the simulator)
#
# Run:  cargo run --release -- launch graph.yaml
# Move C3 to another machine: see graphs/two_machines.yaml.
name: tray-retrieval
clock: lockstep
loops:
  # The 1 kHz control loop (Franka I/O, state estimation, task sequencer, trajectory, OSC, and
  # Franka I/O again for the torque): one thread, one cycle per joint state the robot boundary
  # publishes (each sample of its `robot_state`, here the sim's), in dependency order, at
  # SCHED_FIFO priority 80 where the OS allows it (a warning says how to allow it otherwise).
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us, rt_priority: 80 }
operators:
  sim:
    kind: sim
    # Camera at 30 Hz (at the paper's 10 Hz the sweep, seeds 1-10, is 10/10 too, no retry, the
    # place at 6.08 s median against 5.25 s; the estimate's error p50 / p99 11.2 / 67 mm against
    # 2.2 / 26.2 mm).
    params: { scene: models/scenes/tray_supports.yaml, camera: { rate_hz: 30.0, latency_s: 0.03 } }
    inputs: { torque: franka/torque_cmd, task: task/status }
  pose:
    kind: pose_estimation
    # The pose's detection modelled as 20 ms (its p99 here; the camera delivers each frame
    # 30 ms after capture, sim.camera.latency_s: 50 ms from capture to pose, in either clock).
    params: { latency_ms: 20 }
    inputs: { image: sim/image }
  state:
    kind: state_estimation
    loop: control
    # The constant-velocity tray filter (the default), not the contact-aware one (slides /
    # rests / sticks to the palm, fused with the EE's 1 kHz motion; sweep error medians p50 1.9,
    # p99 22.2 mm against 2.2 / 26.2 mm): with an accurate tray state the first drag truly stops
    # short of T1 and the palm gate retries it (contact-aware 5/20; perfect state 10/10, all
    # retried, median 7.8 s); this filter's lead over the decelerating tray declares T1 early and
    # the lift still succeeds (20/20, no retry, 5.25 s). See README, "The tray estimate".
    # `tray_source: ground_truth` (e.g. --set state.tray_source=ground_truth) feeds the true
    # tray state from `truth` instead: an oracle for experiments, never on hardware.
    params: { tray_filter: { model: constant_velocity } }
    inputs: { joint_state: franka/joint_state, tray_pose: pose/tray_pose, truth: sim/ground_truth }
  task:
    kind: task
    loop: control
    # Lift only with the palm under the tray (estimated centre within 6 cm of the palm's for
    # 0.1 s). If it is not there 0.3 s after the idle time, put the tray back on the supports and
    # drag it again (up to 2 retries; then PalmNotUnderTray, the tray left on the supports).
    # After the third target the palm lets go: C3 holds the tray where it was placed and takes
    # the EE down and back to its start, so the supports carry the tray (see operators/task).
    # Table I's targets; the place (T3) counts only once the tray has stopped (< 5 cm/s), not
    # while it still slides or the estimate runs ahead of it.
    params:
      targets:
        - { tray: [0.45, 0.0, 0.485], ee: [0.45, 0.0, 0.47], idle_s: 0.5 }
        - { tray: [0.45, 0.0, 0.60], ee: [0.45, 0.0, 0.585], idle_s: 3.0 }
        - { tray: [0.7, 0.0, 0.485], ee: [0.6, 0.0, 0.47], idle_s: 0.0, max_speed_mps: 0.05 }
      palm_gate: { retries: 2 }
      release: { ee: [0.55, 0.0, 0.43] }
      # Stop if the EE leaves C3's EE box grown by 5 cm (10 cm along -x: the soft lateral gains
      # let the force carry the EE past C3's x limits: 0.37-0.60 over sweep seeds 1-30 with C3's
      # 0.35-0.65, up to 0.683 in the cycles without reset; 0.297-0.650 with 0.35-0.60), as the
      # paper's authors stopped theirs.
      ee_workspace: { min: [0.25, -0.15, 0.30], max: [0.70, 0.15, 0.75] }
    inputs: { state: state/lcs_state }
  c3:
    kind: c3
    # Table III with two tuned deviations (see the file). C3's delay modelled as 2 ms: the plan
    # age measured at the loop in real time (p50 2.1 ms, one process and split over two
    # network namespaces; C3+ solves in 0.9 ms p50). With 20 ms (C3 at 50 Hz, within the
    # paper's 30-60 Hz) 11 of sweep seeds 1-20 retry the drag and 18 succeed; with 2 ms none
    # retries and 20 succeed, as in real time (README, Experiments). The drag relies on the
    # latency compensation's predicted EE, which runs up to 5.6 cm ahead of the measured one
    # (the run summary says how far; from the measured EE the drag fails: README, "C3 plans our
    # drag from a predicted EE").
    params: { file: params/c3_tray_tuned.yaml, latency_ms: 2 }
    inputs: { state: state/lcs_state, target: task/target }
  trajectory:
    kind: trajectory
    # Plans are checked at the door: every knot's EE inside C3's workspace limits
    # (params/c3_tray_tuned.yaml) plus 10 cm (C3 leaves the horizon's last knot
    # free, and a replan after a hold puts it up to 5.3 cm past x_min), and forces within 50 N.
    params: { ee_box: { min: [0.25, -0.20, 0.25], max: [0.75, 0.20, 0.80] } }
    loop: control
    inputs: { plan: c3/plan, state: state/lcs_state }
  osc:
    kind: osc
    loop: control
    # Soft lateral impedance so the palm can drag the tray (the authors' 200/20 on x, y cancels the
    # force feed-forward at the workspace edge); z keeps 200/20.
    params:
      controller:
        position: { kp_per_s2: [20.0, 20.0, 200.0], kd_per_s: [8.944, 8.944, 20.0], weight: [1.0, 1.0, 1.0] }
      # From the first target on, the authors' gains (lateral Kp 200, Kd 20) re-centre the palm
      # under the tray before the lift and hold it through the lift; from the second on (the
      # place) the soft gain again along x, so the force feed-forward can push the tray the last
      # centimetres onto the supports (with 200/20 the palm stops at C3's EE limit x = 0.6 and
      # the tray 5-6 cm short of T3 in 7 of 20 sweep seeds), and the authors' along y: with the
      # soft y too the EE drifted 3-4 cm sideways in the throw and the tray landed up to 6 cm
      # off T3 (the cycles without reset ended there after 1-3 cycles; with a stiff y 20 of 20
      # cycles in 5 of 5 runs, and the sweep's trays end 0.4-1.9 cm from T3, was 1.3-4.2).
      schedule:
        - { after_target: 1, controller: {} }
        - { after_target: 2, controller: { position: { kp_per_s2: [20.0, 200.0, 200.0], kd_per_s: [8.944, 20.0, 20.0], weight: [1.0, 1.0, 1.0] } } }
    inputs: { joint_state: franka/joint_state, setpoint: trajectory/setpoint, task: task/status }
  report:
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
    # The robot boundary, first and last in each cycle: the robot's joint state out to the
    # stack, then this cycle's OSC torque through the Franka's limits to the robot.
    kind: franka_io
    loop: control
    params: { backend: sim }
    inputs: { robot_state: sim/joint_state, torque: osc/torque }
