# C3 parameters of the tray retrieval task, TUNED for palmflow-sim (crate palmflow-c3, struct
# C3Params), used by graph.yaml. This is params/c3_tray.yaml (the paper's Table III, kept
# verbatim there and pinned by palmflow-c3's tests) with the C3+ projection instead of the exact
# MIQP, the tray velocity kept in C3's initial state, and the three deviations marked below. With it
# graph.yaml truly completes the task in 20 of 20 sweep seeds and 20 of 20 held out (README,
# Experiments).
# Source of the rest: paper Table III ("Full C3 parameters used across all tray retrieval experiments"),
# completed from c3-dairlib-notes.md 3.3 where the table is silent:
#  - G and U velocity entries are 10x smaller than the position entries (0.01), as in the authors' YAML;
#  - rho is the authors' rho_scale (G <- rho G after every ADMM iteration);
#  - the C3+ slack weights (eta) are not in the paper (it used the MIQP); they default to lambda's.
# Three deliberate deviations from Table III, found in closed loop against palmflow-sim (they go
# with graph.yaml's soft lateral OSC gains), each marked below:
#  - Q_v tray linear velocity 50 (Table III: 5);
#  - q_ee_min x 0.35 (Table III: 0.4);
#  - q_ee_max x 0.65 (Table III: 0.6).
scene: supports
N: 5
dt: 0.075
mu: [0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1]   # EE rim x3 (tray/EE), support points x4 (tray/supports)
rho: 4
admm_iterations: 2
gamma: 1.0
w_Q: 50
Q_q: [150, 150, 150, 0, 1, 1, 0, 15000, 15000, 15000]
# Tray linear-velocity weights 50, not 5 (deviation): with 5, C3 plans growing lateral force
# swings while it balances the tray on the palm during the 3 s hold at the second target
# (+-4 cm tray oscillation; 1 of 10 seeded sweep runs holds the tray); 50 damps them (+-1.5 cm;
# 8 of 10 hold it; 16 of sweep seeds 1-30). The runs that lose the tray start the lift with the
# palm 7 cm or more from the tray's centre (the task's palm gate, operators/task). No single
# change tried here (Q_q EE/tray tilt, Q_v tray/angular, R, G/U lambda, q_ee_min x, u limits,
# N, dt, rho, ADMM iterations, MIQP projection, mu, latency max_accel) held the tray in more
# than 8 of seeds 1-10; the best over seeds 1-30 were within one run of 16.
Q_v: [5, 5, 15, 10, 10, 1, 50, 50, 50]
w_R: 50
R: [0.15, 0.15, 0.1]
w_G: { q: 0.1, v: 0.01, lambda: 10, u: 0.1 }
w_U: { q: 0.1, v: 0.01, lambda: 10, u: 3 }
u_min: [-10, -10, 0]
u_max: [10, 10, 30]
# EE x lower limit 0.35, not 0.4 (deviation): the retrieval drag carries the EE past x = 0.4
# (it pulls the tray by friction from its near edge); with 0.4 the next plans must push the EE
# back +x at once, and that drags the tray back off the palm.
q_ee_min: [0.35, -0.1, 0.35]
# EE x upper limit 0.65, not 0.6 (deviation): a tray resting 1.5-2.5 cm beyond its start (as
# the place leaves it for the next cycle) kept the palm 12 cm or more behind its centre, and the
# drag failed there. Measured (lockstep, ground truth): cycles without reset 20, 1, 13, 13, 20 ->
# 20, 18, 20, 20, 18; sweep with +-2.5 cm offsets 18/20 -> 19/20; sweep seeds 1-20 20/20 either
# way (1 retry -> none). The place's EE target stays 0.6 (at 0.65 the cycles fell to 11, 18,
# 10, 10, 14: the tray stopped short of T3).
q_ee_max: [0.65, 0.1, 0.7]
projection: c3_plus      # miqp (the paper's exact projection) | c3_plus (closed form, fast)
qp_backend: riccati      # riccati (fast, exact) | clarabel (oracle)
warm_start: true
miqp: { big_m: 100000, box_bound: 100, max_nodes: 5000 }
# The authors' (D-REB) latency compensation. graph.yaml's drag depends on it: with C3's 2 ms
# delay the predicted EE runs ahead of the measured one up to the clamp (5.6 cm, 9 % of plans in
# the main job), and from the measured EE (use_predicted_x0: false) sweep seeds 1-10 fail 0/10
# (max_accel 5: 1/10, 3: 4/10). See README, "C3 plans our drag from a predicted EE".
latency: { use_predicted_x0: true, solve_time_filter_alpha: 0.95, max_accel: 10, min_ee_speed: 0.01 }
# Measured tray velocity in C3's state (c3_tray.yaml, the paper's configuration, zeroes it as the
# authors' code did; this file, like its projection c3_plus, differs from it there too).
zero_object_velocity: false
