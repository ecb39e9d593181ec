# C3 parameters of the tray rotation task against a wall (crate palmflow-c3, struct C3Params).
# Source: paper Table IV. Notes on the table as printed:
#  - its Q_q lists 9 values for 10 configuration entries; the quaternion has 4 entries, restored
#    as 1000 x 4 (as in c3-dairlib-notes.md's reproduction of the table);
#  - ADMM iterations: the paper's table says 5 (c3-dairlib-notes.md reports 3 in the authors' YAML);
#    the paper is followed here.
#  - G/U velocity entries: 10x smaller than the position entries, as in the tray file.
scene: wall
N: 4
dt: 0.05
mu: [0.8, 0.8, 0.8, 1.0]   # EE rim x3 (tray/EE), wall (tray/wall)
rho: 5
admm_iterations: 5
gamma: 1.0
w_Q: 50
Q_q: [10, 10, 150, 1000, 1000, 1000, 1000, 25, 25, 15000]
Q_v: [5, 5, 5, 1, 1, 500, 5, 5, 5]
w_R: 75
R: [1.9, 0.5, 0.05]
w_G: { q: 0.5, v: 0.05, lambda: 75, u: 1.25 }
w_U: { q: 0.5, v: 0.05, lambda: 50, u: 15 }
u_min: [-10, -10, 0]
u_max: [10, 10, 30]
q_ee_min: [0.45, -0.2, 0.4]
q_ee_max: [0.7, 0.2, 0.5]
projection: c3_plus
qp_backend: riccati
warm_start: true
