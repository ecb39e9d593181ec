# lockstep.yaml with the slow planner on another machine.
name: toy
clock: lockstep
machines:
  robot: {}
  mpc: {}
loops:
  control: { trigger: franka/joint_state, period: 1ms, deadline: 900us }
operators:
  plant: { kind: toy_plant, machine: robot, inputs: { torque: franka/torque_cmd } }
  est: { kind: toy_estimator, machine: robot, loop: control, inputs: { joint_state: franka/joint_state } }
  ctrl: { kind: toy_ctrl, machine: robot, loop: control, params: { kp: 30.0 }, inputs: { state: est/lcs_state, plan: planner/plan } }
  franka: { kind: toy_boundary, machine: robot, loop: control, inputs: { robot_state: plant/joint_state, torque: ctrl/torque } }
  planner: { kind: toy_planner, machine: mpc, params: { latency_s: 0.007, work_max_s: 0.002 }, inputs: { state: est/lcs_state } }
