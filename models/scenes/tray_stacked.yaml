# Tray retrieval with two stacked trays (paper section VII-C, Fig. 9c): tray_supports.yaml with a
# second, identical tray on top of the first. The second tray is a payload, rigidly attached (in
# the paper it rests freely on the first); it has no contact geometry of its own, so only the lower
# tray touches the supports and the palm, as there. Its numbers are models/tray.urdf's: 1 kg,
# inertia about its COM (ixx = iyy = 0.014712536896506383, izz = 0.029387142514970058), COM one
# tray height (0.022 m) above the lower tray's: its frame origin at z = +0.022 in the lower tray's
# frame (its bottom face on the lower rim's top, z = +0.011), its COM at 0.022 - 0.0075113772455
# = 0.0144886227545. Together: 2 kg, COM at z = 0.0034886, the mass doubled as in the paper.
robot:
  urdf: ../panda_with_disk.urdf
  ee_frame: ee_disk
  initial:
    # Table I: EE at [0.55, 0, 0.45], disk flat; IK from the paper authors' q_init.
    ee_position: [0.55, 0.0, 0.45]
    q_guess: [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81]
tray:
  urdf: ../tray.urdf
  position: [0.7, 0.0, 0.485]      # Table I; bottom face on the supports' tops (z = 0.474)
  orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
  payloads:
    - name: second_tray
      mass: 1.0
      position: [0.0, 0.0, 0.014488622754491014]
      inertia: [0.014712536896506383, 0.014712536896506383, 0.029387142514970058, 0.0, 0.0, 0.0]
supports:
  urdf: ../supports.urdf
floor:
  height: 0.0
friction:
  tray_ee: 0.5                     # Table II
  tray_supports: 0.18              # Table II
