# C3 parameters of the tray retrieval task (crate palmflow-c3, struct C3Params): the paper's
# configuration. Source: paper Table III ("Full C3 parameters used across all tray retrieval
# experiments"), with the paper's projection (the exact MIQP), completed from
# c3-dairlib-notes.md where the table is silent:
#  - G and U velocity entries are 10x smaller than the position entries (0.01), as in the authors' YAML (3.3);
#  - rho is the authors' rho_scale (G <- rho G after every ADMM iteration) (3.3);
#  - the tray velocity of C3's state is zero, as in the authors' code, which never estimated it
#    and published zeros (3.9; zero_object_velocity);
#  - the C3+ slack weights (eta) are not in the paper (it used the MIQP); they default to lambda's.
# Pinned by palmflow-c3's tests (tests/params.rs). graphs/paper.yaml uses it; graph.yaml uses c3_tray_tuned.yaml.
scene: supports
N: 5
dt: 0.075
mu: [0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1]   # EE rim x3 (tray/EE), support points x4 (tray/supports)
rho: 4
admm_iterations: 2
gamma: 1.0
w_Q: 50
Q_q: [150, 150, 150, 0, 1, 1, 0, 15000, 15000, 15000]
Q_v: [5, 5, 15, 10, 10, 1, 5, 5, 5]
w_R: 50
R: [0.15, 0.15, 0.1]
w_G: { q: 0.1, v: 0.01, lambda: 10, u: 0.1 }
w_U: { q: 0.1, v: 0.01, lambda: 10, u: 3 }
u_min: [-10, -10, 0]
u_max: [10, 10, 30]
q_ee_min: [0.4, -0.1, 0.35]
q_ee_max: [0.6, 0.1, 0.7]
projection: miqp         # miqp (the paper's exact projection) | c3_plus (closed form, fast)
qp_backend: riccati      # riccati (fast, exact) | clarabel (oracle)
warm_start: true
miqp: { big_m: 100000, box_bound: 100, max_nodes: 5000 }
latency: { use_predicted_x0: true, solve_time_filter_alpha: 0.95, max_accel: 10, min_ee_speed: 0.01 }
zero_object_velocity: true   # x0's tray velocity (w, v) set to 0 before planning, as the authors' code
