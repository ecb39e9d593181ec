name: toy
clock: lockstep
operators:
  plant: { kind: toy_plant, inputs: { torque: b/torque_cmd } }
  b: { kind: toy_boundary, inputs: { robot_state: plant/joint_state, torque: ctrl/torque } }
  est: { kind: toy_estimator, inputs: { joint_state: b/joint_state } }
  ctrl: { kind: toy_ctrl, inputs: { state: est/lcs_state } }
