name: toy
clock: lockstep
machines:
  robot: {}
  mpc: {}
loops:
  control: { trigger: plant/joint_state }
operators:
  plant: { kind: toy_plant, machine: robot, inputs: { torque: relay/torque } }
  est: { kind: toy_estimator, machine: robot, loop: control, inputs: { joint_state: plant/joint_state } }
  ctrl: { kind: toy_ctrl, machine: mpc, loop: control, inputs: { state: est/lcs_state } }
  relay: { kind: toy_relay, machine: robot, loop: control, inputs: { torque: ctrl/torque } }
