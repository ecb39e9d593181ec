//! The simulated Franka: limits applied in front of the simulator, exactly.

use std::path::Path;

use palmflow_franka_io::{CycleReport, FrankaLimits, LimitCounters, Limiter, NJ};
use palmflow_sim::Sim;

/// A [`Sim`] driven through a [`Limiter`], one 1 ms cycle at a time.
struct SimFranka {
    sim: Sim,
    limiter: Limiter,
}

/// The measured state after a cycle.
struct Measured {
    q: [f64; NJ],
    tau_measured: [f64; NJ],
}

impl SimFranka {
    fn new(sim: Sim, limits: FrankaLimits, tau_initial: &[f64; NJ]) -> Option<SimFranka> {
        Some(SimFranka { sim, limiter: Limiter::new(limits, tau_initial).ok()? })
    }
    /// Limit `cmd` (None: no command arrived), step the simulator, return what the joints measure.
    fn cycle(&mut self, cmd: Option<&[f64; NJ]>) -> (Measured, CycleReport) {
        let v = self.sim.v();
        let (tau, rep) = self.limiter.apply(cmd, &v);
        self.sim.step(&tau);
        (Measured { q: self.sim.q(), tau_measured: self.sim.tau_measured() }, rep)
    }
    fn sim(&self) -> &Sim {
        &self.sim
    }
    fn counters(&self) -> &LimitCounters {
        self.limiter.counters()
    }
}

fn franka() -> (SimFranka, [f64; 7]) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/scenes/tray_supports.yaml");
    let sim = Sim::from_scene_file(scene).unwrap();
    let model = sim.model().unwrap();
    let mut data = palmflow_model::Data::new(model);
    let g = palmflow_model::gravity(model, &mut data, &sim.q()).unwrap();
    let g: [f64; 7] = std::array::from_fn(|i| g[i]);
    (SimFranka::new(sim, FrankaLimits::default(), &g).unwrap(), g)
}

#[test]
fn torque_rate_violation_is_clamped_exactly_in_the_sim_backend() {
    let (mut f, g) = franka();
    let mut cmd = g;
    cmd[0] += 3.5; // a 3.5 N m step: 1 N m per cycle at most
    cmd[5] -= 2.0;
    let expect0 = [1.0, 2.0, 3.0, 3.5, 3.5];
    let expect5 = [-1.0, -2.0, -2.0, -2.0, -2.0];
    for k in 0..5 {
        let (state, rep) = f.cycle(Some(&cmd));
        assert_eq!(state.tau_measured[0] - g[0], expect0[k], "cycle {k}");
        assert_eq!(state.tau_measured[5] - g[5], expect5[k], "cycle {k}");
        assert_eq!(rep.rate_clamped, k < 3);
        assert_eq!(state.tau_measured[2], g[2]);
    }
    assert_eq!(f.counters().rate_clamped, 3);
    assert_eq!(f.counters().rate_clamped_joint[0], 3);
    assert_eq!(f.counters().rate_clamped_joint[5], 1);
    assert!((f.sim().time() - 0.005).abs() < 1e-15);
}

#[test]
fn missed_and_nan_commands_hold_the_last_torque_in_the_sim() {
    let (mut f, g) = franka();
    let (s1, _) = f.cycle(Some(&g));
    let (s2, r2) = f.cycle(None);
    let mut bad = g;
    bad[1] = f64::NAN;
    let (s3, r3) = f.cycle(Some(&bad));
    assert!(r2.missed && r3.rejected_nan);
    assert_eq!(s2.tau_measured, s1.tau_measured);
    assert_eq!(s3.tau_measured, s1.tau_measured);
    assert!(s3.q.iter().all(|x| x.is_finite()));
    // Gravity held: the arm does not move.
    let dq = s3.q.iter().zip(&s1.q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(dq < 1e-12, "{dq}");
    assert_eq!((f.counters().missed, f.counters().rejected_nan), (1, 1));
}
