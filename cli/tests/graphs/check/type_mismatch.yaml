name: toy
clock: lockstep
loops:
  control: { trigger: plant/joint_state }
operators:
  plant: { kind: toy_plant, inputs: { torque: ctrl/torque } }
  ctrl: { kind: toy_ctrl, loop: control, inputs: { state: plant/joint_state } }
