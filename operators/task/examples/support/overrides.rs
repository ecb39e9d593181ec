//! Experiment knobs for the closed-loop example: `KEY=VALUE` pairs that change a
//! [`ClosedLoopConfig`] (C3 weights, OSC gains, scene geometry, start state, noise seed).
//! For exploration only; the defaults are the tuned configuration.
use palmflow_task::closed_loop::ClosedLoopConfig;

fn envf_early(get: &dyn Fn(&str) -> Option<String>, k: &str) -> Option<f64> {
    get(k).map(|v| v.parse::<f64>().unwrap())
}

pub fn apply(cfg: &mut ClosedLoopConfig) {
    apply_with(cfg, &|k: &str| std::env::var(k).ok());
}

pub fn apply_with(cfg: &mut ClosedLoopConfig, get: &dyn Fn(&str) -> Option<String>) {
    if get("PAPER").is_some() {
        // The untuned configuration: Table III (params/c3_tray.yaml) and the authors' OSC gains.
        let root = palmflow_task::closed_loop::repo_root();
        cfg.c3 = palmflow_c3::C3Params::from_yaml_file(&root.join("params/c3_tray.yaml")).unwrap();
        cfg.osc = palmflow_osc::OscParams::default();
    }
    if let Some(v) = envf_early(get, "EEW") {
        cfg.trajectory.ee_weight_n = [0.0, 0.0, -v];
    }
    if get("C3_MIQP").is_some() {
        cfg.c3.projection = palmflow_c3::params::ProjectionKind::Miqp;
    }
    let envf = |k: &str| get(k).map(|v| v.parse::<f64>().unwrap());
    if let Some(v) = envf("ADMM") {
        cfg.c3.admm_iterations = v as usize;
    }
    if let Some(v) = envf("RHO") {
        cfg.c3.rho = v;
    }
    if let Some(v) = envf("GL") {
        cfg.c3.w_G.lambda = v;
    }
    if let Some(v) = envf("UL") {
        cfg.c3.w_U.lambda = v;
    }
    if let Some(v) = envf("UU") {
        cfg.c3.w_U.u = v;
    }
    if let Some(v) = envf("GU") {
        cfg.c3.w_G.u = v;
    }
    if let Some(v) = envf("QT") {
        for i in 7..10 {
            cfg.c3.Q_q[i] = v;
        }
    }
    if let Some(v) = envf("QEE") {
        for i in 0..3 {
            cfg.c3.Q_q[i] = v;
        }
    }
    if let Some(v) = envf("WR") {
        cfg.c3.w_R = v;
    }
    if let Some(v) = envf("XMAX") {
        cfg.c3.q_ee_max[0] = v;
    }
    if let Some(v) = envf("KP") {
        cfg.osc.position.kp_per_s2 = [v; 3];
        cfg.osc.position.kd_per_s = [2.0 * v.sqrt(); 3];
    }
    if let Some(v) = envf("UZMAX") {
        cfg.c3.u_max[2] = v;
    }
    if let Some(v) = envf("UXMAX") {
        cfg.c3.u_max[0] = v;
        cfg.c3.u_min[0] = -v;
        cfg.c3.u_max[1] = v;
        cfg.c3.u_min[1] = -v;
    }
    if let Some(v) = envf("GX") {
        cfg.c3.w_G.q = v;
        cfg.c3.w_G.v = v / 10.0;
    }
    if let Some(v) = envf("UX") {
        cfg.c3.w_U.q = v;
        cfg.c3.w_U.v = v / 10.0;
    }
    if let Some(v) = envf("GE") {
        cfg.c3.w_G.eta = Some(v);
    }
    if let Some(v) = envf("UE") {
        cfg.c3.w_U.eta = Some(v);
    }
    if let Some(v) = envf("QV") {
        for i in 0..3 {
            cfg.c3.Q_v[i] = v;
        }
    }
    if let Some(v) = envf("QVT") {
        for i in 6..9 {
            cfg.c3.Q_v[i] = v;
        }
    }
    if let Some(v) = envf("MAXACC") {
        cfg.c3.latency.max_accel = v;
    }
    if let Some(v) = envf("SUPX") {
        // Move the second support point line from x = 0.7 to v.
        for c in cfg.c3_scene.contacts.iter_mut() {
            if let palmflow_c3::scene::ContactShape::Sphere { center, .. } = &mut c.shape
                && c.body == palmflow_c3::scene::ContactBody::World
                && (center.x - 0.7).abs() < 1e-9
            {
                center.x = v;
            }
        }
    }
    if get("LIFT").is_some() {
        // Start with the tray on the palm at the first target; the task is the lift and the place.
        cfg.ee_initial_m = Some([0.45, 0.0, 0.469]);
        cfg.tray_offset_m = [-0.25, 0.0, 0.0];
        cfg.task.targets.remove(0);
    }
    if let Some(v) = envf("KPXY") {
        for i in 0..2 {
            cfg.osc.position.kp_per_s2[i] = v;
            cfg.osc.position.kd_per_s[i] = 2.0 * v.sqrt();
        }
    }
    if let Some(v) = envf("KPXY_AFTER") {
        // Lateral EE gains from the first target on (ClosedLoopConfig::osc_after_first_target).
        let mut p = cfg.osc.clone();
        for i in 0..2 {
            p.position.kp_per_s2[i] = v;
            p.position.kd_per_s[i] = 2.0 * v.sqrt();
        }
        cfg.osc_after_first_target = Some(p);
    }
    if let Some(v) = envf("KDXY_AFTER")
        && let Some(p) = cfg.osc_after_first_target.as_mut()
    {
        p.position.kd_per_s[0] = v;
        p.position.kd_per_s[1] = v;
    }
    if let Some(v) = envf("KDXY") {
        for i in 0..2 {
            cfg.osc.position.kd_per_s[i] = v;
        }
    }
    if let Some(v) = envf("C3N") {
        cfg.c3.N = v as usize;
    }
    if let Some(v) = envf("C3DT") {
        cfg.c3.dt = v;
    }
    if let Some(v) = envf("KPZ") {
        cfg.osc.position.kp_per_s2[2] = v;
        cfg.osc.position.kd_per_s[2] = 2.0 * v.sqrt();
    }
    if get("PERFECT").is_some() {
        cfg.pose_period_s = 0.001;
        cfg.pose_latency_s = 0.0;
    }
    if let Some(v) = envf("APSD") {
        cfg.tray_filter.accel_psd = v;
        cfg.tray_filter.ang_accel_psd = v;
    }
    if let Some(v) = envf("APSDLIN") {
        cfg.tray_filter.accel_psd = v;
    }
    if let Some(v) = envf("APSDANG") {
        cfg.tray_filter.ang_accel_psd = v;
    }
    if let Some(v) = envf("MAXEXT") {
        cfg.tray_filter.max_extrapolation_s = v;
    }
    if let Some(v) = envf("QQ") {
        cfg.c3.Q_q[4] = v;
        cfg.c3.Q_q[5] = v;
    }
    if let Some(v) = envf("QW") {
        cfg.c3.Q_v[3] = v;
        cfg.c3.Q_v[4] = v;
    }
    if let Some(v) = envf("XMIN") {
        cfg.c3.q_ee_min[0] = v;
    }
    if let Some(v) = envf("SEED") {
        cfg.pose_noise = palmflow_task::closed_loop::PoseNoise { pos_std_m: 0.001, rot_std_rad: 0.01, seed: v as u64 };
        cfg.tray_offset_m = palmflow_task::closed_loop::sweep_config(cfg, v as u64).tray_offset_m;
    }
    if let Some(v) = envf("LIFTOFF") {
        cfg.tray_offset_m[0] += v;
    }
    if get("PLACE").is_some() {
        cfg.ee_initial_m = Some([0.45, 0.0, 0.584]);
        cfg.tray_offset_m = [-0.25, 0.0, 0.115];
        cfg.task.targets.remove(0);
        cfg.task.targets.remove(0);
    }
    if let Some(v) = envf("T1IDLE") {
        cfg.task.targets[0].idle_s = v;
    }
    if let Some(v) = envf("T1X") {
        cfg.task.targets[0].tray[0] = v;
        cfg.task.targets[0].ee[0] = v.min(0.6);
    }
    if let Some(v) = envf("TSIM") {
        cfg.max_sim_time_s = v;
    }
    if get("NO_PRED").is_some() {
        cfg.c3.latency.use_predicted_x0 = false;
    }
    if let Some(v) = envf("MUEE") {
        // C3's tray/EE friction coefficient (its first three contacts; Table III 0.6, the sim 0.5).
        for m in cfg.c3.mu.iter_mut().take(3) {
            *m = v;
        }
    }
    if let Some(v) = envf("MUSUP") {
        // C3's tray/support friction coefficient (contacts 4-7; Table III 0.1, the sim 0.18).
        for m in cfg.c3.mu.iter_mut().skip(3) {
            *m = v;
        }
    }
    if let Some(v) = envf("POSE_PERIOD") {
        cfg.pose_period_s = v;
    }
    if let Some(v) = envf("POSE_LAT") {
        cfg.pose_latency_s = v;
    }
    if let Some(v) = envf("POSE_STD") {
        // Tray pose noise, m (orientation noise v * 10 rad/m), after SEED.
        cfg.pose_noise.pos_std_m = v;
        cfg.pose_noise.rot_std_rad = 10.0 * v;
    }
    if let Some(v) = envf("GATE") {
        cfg.task.palm_gate = Some(palmflow_task::PalmGate { max_offset_m: v, ..Default::default() });
    }
    if get("NO_GATE").is_some() {
        cfg.task.palm_gate = None;
    }
    if get("NO_SCHEDULE").is_some() {
        cfg.osc_after_first_target = None;
    }
    if let Some(v) = get("C3_LAT") {
        cfg.c3_latency_s = v.parse().unwrap();
        cfg.c3_period_s = cfg.c3_latency_s.max(0.001);
    }
}
