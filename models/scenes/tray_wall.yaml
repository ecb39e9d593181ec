# Tray rotation with an external wall (paper section VII-F, appendix X-B): the tray is balanced on
# the EE, rotated about 45 degrees about z (quaternion [0.925, 0, 0, 0.38] normalised), offset
# toward the wall, which stands 0.3 m to the side.
robot:
  urdf: ../panda_with_disk.urdf
  ee_frame: ee_disk
  initial:
    # q_lcs,init: EE at [0.55, 0, 0.469]: palm top (z + 0.005) touches the tray bottom (0.474).
    ee_position: [0.55, 0.0, 0.469]
    q_guess: [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81]
tray:
  urdf: ../tray.urdf
  position: [0.55, 0.02, 0.485]
  orientation_wxyz: [0.924988, 0.0, 0.0, 0.379995]
wall:
  urdf: ../wall.urdf
floor:
  height: 0.0
friction:
  tray_ee: 0.5                     # Table II (the MPC of Table IV assumes 0.8)
  tray_wall: 1.0                   # taped rim; Table IV value
