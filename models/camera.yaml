# The camera and the AprilTags on the tray: the one place for these facts. The simulator renders
# with them (palmflow-sim: the defaults of `camera` and of the scene's `tags`) and the pose
# estimator inverts them (palmflow-pose-estimation: the defaults of `estimator.camera`, `tags`
# and `z_plate_top_m`); both read this file when they are built (include_str!), and a graph
# that sets one side's values must set the other's to match. A real camera replaces `camera`
# by its calibration.
#
# Pinhole camera: image size, intrinsics (pixels, pixel centres at integers), the camera centre
# in world and a world point on its optical axis (the image x axis is horizontal). Above and in
# front of the supports, on the far side from the robot base, looking at the middle of the
# tray's working area of Table I; fx 600 px is a 56 degree horizontal field of view.
camera:
  width_px: 640
  height_px: 480
  fx_px: 600.0
  fy_px: 600.0
  cx_px: 319.5
  cy_px: 239.5
  position_m: [1.30, 0.0, 1.20]
  look_at_m: [0.58, 0.0, 0.50]
# tag36h11 tags on the tray's plate top (tray frame, z = z_plate_top_m): centre, rotation about
# tray z (printed columns along (cos yaw, sin yaw, 0), rows along (sin yaw, -cos yaw, 0), so a tag
# reads correctly from above), width of the black border square. Ids 0-7 at radius 0.16 m every
# 45 degrees, each turned to face outwards: centre 0.16 (cos a, sin a), yaw a = k pi/4, written
# to the last bit; their quiet rings end 0.011 m inside the rim (tray radius 0.228 m).
tags:
  - { id: 0, center_m: [0.16, 0.0], yaw_rad: 0.0, size_m: 0.06 }
  - { id: 1, center_m: [0.11313708498984762, 0.11313708498984759], yaw_rad: 0.7853981633974483, size_m: 0.06 }
  - { id: 2, center_m: [9.797174393178826e-18, 0.16], yaw_rad: 1.5707963267948966, size_m: 0.06 }
  - { id: 3, center_m: [-0.11313708498984759, 0.11313708498984762], yaw_rad: 2.356194490192345, size_m: 0.06 }
  - { id: 4, center_m: [-0.16, 1.959434878635765e-17], yaw_rad: 3.141592653589793, size_m: 0.06 }
  - { id: 5, center_m: [-0.11313708498984763, -0.11313708498984759], yaw_rad: 3.9269908169872414, size_m: 0.06 }
  - { id: 6, center_m: [-2.9391523179536474e-17, -0.16], yaw_rad: 4.71238898038469, size_m: 0.06 }
  - { id: 7, center_m: [0.11313708498984758, -0.11313708498984763], yaw_rad: 5.497787143782138, size_m: 0.06 }
# The plate top in the tray frame: the tray origin is at half its 0.022 m height, the plate is
# 0.004 m thick (models/tray.urdf): -0.011 + 0.004, as the simulator computes it, to the last bit.
z_plate_top_m: -0.006999999999999999
