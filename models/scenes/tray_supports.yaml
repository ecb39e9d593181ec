# Tray retrieval (paper section VII, Tables I and II): the tray rests on the two supports, the EE
# disk waits under its overhanging part. Geometry and masses come from the URDFs.
robot:
  urdf: ../panda_with_disk.urdf
  ee_frame: ee_disk
  initial:
    # Table I: EE at [0.55, 0, 0.45], disk flat; IK from the paper authors' q_init
    # (joint 2 near 1.6 rad, elbow down).
    ee_position: [0.55, 0.0, 0.45]
    q_guess: [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81]
tray:
  urdf: ../tray.urdf
  position: [0.7, 0.0, 0.485]      # Table I; bottom face on the supports' tops (z = 0.474)
  orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
supports:
  urdf: ../supports.urdf
floor:
  height: 0.0
friction:
  tray_ee: 0.5                     # Table II
  tray_supports: 0.18              # Table II
