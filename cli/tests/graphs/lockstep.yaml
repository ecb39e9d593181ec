# Toy mirror of the real graph: plant (clock source, like the sim) -> control loop
# (franka -> estimator -> ctrl -> franka, like franka_io -> state_estimation -> osc -> franka_io:
# the boundary forwards the joint state first and sends this cycle's torque last) -> plant (feedback edge),
# and a slow planner with a modelled latency (like C3) feeding the loop.
name: toy
clock: lockstep
loops:
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us }
operators:
  plant: { kind: toy_plant, inputs: { torque: franka/torque_cmd } }
  est: { kind: toy_estimator, loop: control, inputs: { joint_state: franka/joint_state } }
  ctrl: { kind: toy_ctrl, loop: control, params: { kp: 30.0 }, inputs: { state: est/lcs_state, plan: planner/plan } }
  franka: { kind: toy_boundary, loop: control, inputs: { robot_state: plant/joint_state, torque: ctrl/torque } }
  planner: { kind: toy_planner, params: { latency_s: 0.007, work_max_s: 0.002 }, inputs: { state: est/lcs_state } }
