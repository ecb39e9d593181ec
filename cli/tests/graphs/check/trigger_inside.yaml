name: toy
clock: lockstep
loops:
  control: { trigger: est/lcs_state, period: 1ms }
operators:
  plant: { kind: toy_plant, inputs: { torque: franka/torque_cmd } }
  franka: { kind: toy_boundary, loop: control, inputs: { robot_state: plant/joint_state, torque: ctrl/torque } }
  est: { kind: toy_estimator, loop: control, inputs: { joint_state: franka/joint_state } }
  ctrl: { kind: toy_ctrl, loop: control, inputs: { state: est/lcs_state } }
