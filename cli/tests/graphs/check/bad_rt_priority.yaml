name: toy
clock: lockstep
loops:
  control: { trigger: plant/joint_state, deadline: 900us, rt_priority: 120 }
operators:
  plant: { kind: toy_plant, inputs: { torque: relay/torque } }
  est: { kind: toy_estimator, loop: control, inputs: { joint_state: plant/joint_state } }
  ctrl: { kind: toy_ctrl, loop: control, inputs: { state: est/lcs_state } }
  relay: { kind: toy_relay, loop: control, inputs: { torque: ctrl/torque } }
