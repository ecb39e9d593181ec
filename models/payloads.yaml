# Payloads of the paper's model-error experiments (section VII-C, Fig. 9): the objects put on the
# tray without telling the controller. The one place these numbers live: load them with
# `palmflow_sim::scene::load_payloads` and pass them on as the sim's `payloads` parameter (moved
# to where they stand with `Payload::translated`). The simulator attaches a payload rigidly to the
# tray (in the paper it rests freely on it).
#
# Format (`palmflow_sim::scene::Payload`): mass [kg]; position = COM in the tray frame [m] with
# the object standing at the tray's centre; inertia about the COM in tray axes,
# [ixx, iyy, izz, ixy, ixz, iyz] [kg m^2]. Objects stand on the tray's plate: its top face is at
# z = -0.007 in the tray frame (models/tray.urdf: plate 0.004 m thick, bottom face at -0.011; the
# rim's top at +0.011 is not where things stand).
payloads:
  # Household mug, 0.319 kg (paper), 0.080 m outer diameter, 0.095 m tall, standing upright.
  # Modelled as uniform ceramic: a base disk (radius R = 0.040, 0.008 thick) and a wall (ring
  # R = 0.040, inner radius 0.035, 0.087 tall above the base); the handle is lumped into them
  # (it would move the COM ~5 mm off the axis). Volumes 4.0212e-5 + 1.0249e-4 m^3, so density
  # 2235 kg/m^3 (stoneware 2200-2400): base 0.08989 kg, wall 0.22911 kg.
  # COM above the mug's bottom: (0.08989 * 0.004 + 0.22911 * 0.0515) / 0.319 = 0.0381153 m, so
  # z = -0.007 + 0.0381153 = 0.0311153 in the tray frame.
  # ixx = iyy = sum over base and wall of m (3 (R^2 + r^2) + h^2) / 12 + m d^2 (r = 0 for the base;
  # d: their centres' distance from the COM) = 4.8842e-4; izz = base m R^2 / 2 + wall m (R^2 + r^2) / 2 = 3.9553e-4.
  - name: mug
    mass: 0.319
    position: [0.0, 0.0, 0.0311153]
    inertia: [4.884193e-4, 4.884193e-4, 3.955306e-4, 0.0, 0.0, 0.0]
  # Sugar box (YCB 004): 0.038 x 0.089 x 0.175 m, lying flat on its largest face with its long
  # side along the tray's x. Mass 0.515 kg as the paper weighs it (the YCB data set lists 0.514).
  # Uniform solid box: COM at half its 0.038 m height, z = -0.007 + 0.019 = 0.012;
  # ixx = m (0.089^2 + 0.038^2) / 12 = 4.0191e-4, iyy = m (0.175^2 + 0.038^2) / 12 = 1.37629e-3,
  # izz = m (0.175^2 + 0.089^2) / 12 = 1.65427e-3. Its top (z = 0.031) stands above the rim.
  - name: sugar_box
    mass: 0.515
    position: [0.0, 0.0, 0.012]
    inertia: [4.019146e-4, 1.376295e-3, 1.654266e-3, 0.0, 0.0, 0.0]
