//! The simulated world: arm (optional), free bodies, static boxes, contact pairs, and the step.

use nalgebra::{Isometry3, Matrix3, SMatrix, Vector3};

use crate::arm::Arm;
use crate::body::{FreeBody, MassProperties};
use crate::error::SimError;
use crate::geometry::{Narrowphase, ParryShape, Shape};
use crate::manifold::{Manifold, contact_manifold};
use crate::solver::{
    ArmVec, BodyBlock, Constraint, NV, PatchState, RowKind, SolveStats, SolveStatus, SolverParams, Twist, solve,
    tangents,
};

/// Most constraints (contact points and limit rows) in one step; more are dropped and counted.
pub const MAX_CONSTRAINTS: usize = 256;

/// What a collision geometry is attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    /// Fixed in the world.
    Static,
    /// Free body `k`.
    Body(usize),
    /// Arm geom frame `i` (see [`crate::SimConfig`]).
    Link(usize),
}

/// A collision geometry.
#[derive(Clone, Debug)]
pub struct Geom {
    pub name: String,
    pub shape: Shape,
    pub owner: Owner,
    /// What the geom is in the scene (contact results name pairs by it).
    pub kind: GeomKind,
    /// Pose of the shape in its owner's frame (the world for statics).
    pub x_owner_geom: Isometry3<f64>,
    pub(crate) parry: ParryShape,
}

impl Geom {
    pub fn new(name: &str, shape: Shape, owner: Owner, x_owner_geom: Isometry3<f64>) -> Geom {
        Geom {
            name: name.to_string(),
            parry: ParryShape::new(&shape),
            shape,
            owner,
            kind: GeomKind::Other,
            x_owner_geom,
        }
    }
    /// The same geom, of kind `kind`.
    pub fn with_kind(mut self, kind: GeomKind) -> Geom {
        self.kind = kind;
        self
    }
}

/// What a geom is in the task's scene, by the scene section that made it: a stable identity for
/// contact results, whatever the order of the pairs or the names in the URDFs. The same type the
/// ground-truth message carries.
pub use palmflow_messages::SimBody as GeomKind;

/// A pair of geoms that may touch, with its Coulomb friction coefficient.
#[derive(Clone, Debug)]
pub struct ContactPair {
    /// Report name, e.g. `tray/ee_disk`.
    pub name: String,
    /// Geom indices; the contact normal points from b to a and forces are reported on a.
    pub a: usize,
    pub b: usize,
    pub mu: f64,
}

/// An external wrench on a free body during `[t_start_s, t_start_s + duration_s)` (sim time [s]).
///
/// It acts, constant, on every substep whose midpoint lies in that window, so its impulse is
/// `force_w * n h` with `n` those substeps (`h` = [`Sim::substep_dt`]): exactly
/// `force_w * duration_s` when both ends lie on the substep grid, within `|force_w| h` otherwise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScheduledWrench {
    pub body: usize,
    pub t_start_s: f64,
    pub duration_s: f64,
    /// Force [N, world].
    pub force_w: Vector3<f64>,
    /// Pure torque [N m, world] (in addition to the moment of the force).
    pub torque_w: Vector3<f64>,
    /// Point of application in the body frame [m].
    pub p_b_point: Vector3<f64>,
}

/// A free rigid body to simulate.
#[derive(Clone, Debug)]
pub struct BodyConfig {
    pub name: String,
    pub mass: MassProperties,
    /// Initial pose of the body frame.
    pub x_w_b: Isometry3<f64>,
    /// Initial velocity of the body-frame origin [m/s, world].
    pub v_w: Vector3<f64>,
    /// Initial angular velocity [rad/s, world].
    pub w_w: Vector3<f64>,
}

/// The arm part of a configuration.
pub struct ArmConfig {
    pub model: palmflow_model::Model,
    /// Initial joint positions [rad].
    pub q0: [f64; NV],
    /// Frames carrying geoms (by name, e.g. `ee_disk`, `panda_link5`), index = `Owner::Link(i)`.
    pub geom_frames: Vec<String>,
    /// The EE frame reported by [`Sim::ee_pose`].
    pub ee_frame: String,
}

/// A fully resolved simulation (what a scene file becomes).
pub struct SimConfig {
    /// Control period [s]; [`Sim::step`] advances this much. Default 0.001.
    pub dt_s: f64,
    /// Substeps per control period. Default 1.
    pub substeps: usize,
    /// Gravity on free bodies [m/s^2]; the arm uses its model's gravity (must agree).
    pub gravity: Vector3<f64>,
    pub arm: Option<ArmConfig>,
    pub bodies: Vec<BodyConfig>,
    pub geoms: Vec<Geom>,
    pub pairs: Vec<ContactPair>,
    pub wrenches: Vec<ScheduledWrench>,
    pub solver: SolverParams,
}

/// Contact force of one pair in the last step.
#[derive(Clone, Debug, PartialEq)]
pub struct PairReport {
    pub name: String,
    /// Kinds of geoms a and b.
    pub kinds: [GeomKind; 2],
    /// Total force on geom a from geom b [N, world] (impulse / step).
    pub force_w: Vector3<f64>,
    /// Total moment of those forces about the world origin [N m, world].
    pub torque_w: Vector3<f64>,
    /// Points with a positive normal force (a face-face patch's friction samples carry none and
    /// are not counted).
    pub active_points: usize,
    /// Of which sliding (friction on the cone boundary; for a patch: all of its friction samples
    /// on their bounds).
    pub sliding_points: usize,
    /// Smallest gap among the generated points [m] (negative = penetration); +inf if none.
    pub min_gap: f64,
}

/// One contact point of the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPointReport {
    pub pair: usize,
    /// Point on geom b [m, world].
    pub p_w: Vector3<f64>,
    /// Normal from b to a.
    pub n_w: Vector3<f64>,
    /// Force on a [N, world].
    pub force_w: Vector3<f64>,
    pub gap: f64,
    pub sliding: bool,
}

/// Counters and solver outcome of the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Solver result of the last substep.
    pub solve: SolveStats,
    /// Constraints dropped because [`MAX_CONSTRAINTS`] was exceeded (cumulative).
    pub dropped_constraints: u64,
    /// Substeps whose solve stopped at the iteration limit (cumulative).
    pub unconverged_solves: u64,
}

/// Normal velocity target of a gap [m/s]: close an open gap within the step, remove a fraction
/// `erp` of a penetration.
fn bias(params: &SolverParams, gap: f64, h: f64) -> f64 {
    if gap >= 0.0 { -gap / h } else { -params.erp * gap / h }
}

/// The simulator. Stepped by the caller ([`Sim::step`]), deterministic.
pub struct Sim {
    pub(crate) dt_s: f64,
    substeps: usize,
    gravity: Vector3<f64>,
    time_s: f64,
    steps: u64,
    pub(crate) arm: Option<Arm>,
    pub(crate) bodies: Vec<FreeBody>,
    body_names: Vec<String>,
    geoms: Vec<Geom>,
    pairs: Vec<ContactPair>,
    wrenches: Vec<ScheduledWrench>,
    params: SolverParams,
    // Scratch, sized at setup.
    np: Narrowphase,
    manifold: Manifold,
    constraints: Vec<Constraint>,
    warm_keys: Vec<u64>,
    warm_lambda: Vec<Vector3<f64>>,
    /// Per pair: its face-face patch's state (solver scratch) and whether all its friction samples
    /// slide (report scratch).
    patches: Vec<PatchState>,
    patch_sliding: Vec<bool>,
    body_v: Vec<Twist>,
    body_v_free: Vec<Twist>,
    body_f: Vec<(Vector3<f64>, Vector3<f64>)>,
    geom_poses: Vec<Isometry3<f64>>,
    pair_reports: Vec<PairReport>,
    point_reports: Vec<ContactPointReport>,
    stats: StepStats,
}

impl Sim {
    /// Builds the simulator from a resolved configuration. Checks that no pair interpenetrates at
    /// the initial state.
    pub fn new(cfg: SimConfig) -> Result<Sim, SimError> {
        Self::new_named(cfg, "<config>")
    }

    pub(crate) fn new_named(cfg: SimConfig, file: &str) -> Result<Sim, SimError> {
        if !(cfg.dt_s > 0.0 && cfg.dt_s.is_finite()) || cfg.substeps == 0 {
            return Err(SimError::invalid(
                file,
                "dt_s / substeps",
                "dt_s > 0 and substeps >= 1",
                format!("dt_s = {}, substeps = {}", cfg.dt_s, cfg.substeps),
                "use e.g. dt_s: 0.001, substeps: 1",
            ));
        }
        let arm = match cfg.arm {
            Some(a) => {
                if a.model.nv() != NV {
                    return Err(SimError::invalid(
                        file,
                        "robot.urdf",
                        "a 7-joint arm",
                        format!("{} joints", a.model.nv()),
                        "use models/panda_with_disk.urdf",
                    ));
                }
                let mut frames = Vec::new();
                for n in &a.geom_frames {
                    frames.push(
                        a.model
                            .frame(n)
                            .map_err(|e| SimError::invalid(file, "robot", "frames of the URDF", n, e.to_string()))?,
                    );
                }
                let ee = a.model.frame(&a.ee_frame).map_err(|e| {
                    SimError::invalid(file, "robot.ee_frame", "a frame of the URDF", &a.ee_frame, e.to_string())
                })?;
                Some(Arm::new(a.model, ArmVec::from_column_slice(&a.q0), frames, ee))
            }
            None => None,
        };
        let bodies: Vec<FreeBody> =
            cfg.bodies.iter().map(|b| FreeBody::new(b.mass, &b.x_w_b, &b.v_w, &b.w_w)).collect();
        let nb = bodies.len();
        let n_pairs = cfg.pairs.len();
        let pair_reports = cfg
            .pairs
            .iter()
            .map(|p| PairReport {
                name: p.name.clone(),
                kinds: [cfg.geoms[p.a].kind, cfg.geoms[p.b].kind],
                force_w: Vector3::zeros(),
                torque_w: Vector3::zeros(),
                active_points: 0,
                sliding_points: 0,
                min_gap: f64::INFINITY,
            })
            .collect();
        let mut sim = Sim {
            dt_s: cfg.dt_s,
            substeps: cfg.substeps,
            gravity: cfg.gravity,
            time_s: 0.0,
            steps: 0,
            arm,
            bodies,
            body_names: cfg.bodies.iter().map(|b| b.name.clone()).collect(),
            geom_poses: vec![Isometry3::identity(); cfg.geoms.len()],
            geoms: cfg.geoms,
            pairs: cfg.pairs,
            wrenches: cfg.wrenches,
            params: cfg.solver,
            np: Narrowphase::new(),
            manifold: Manifold::default(),
            constraints: Vec::with_capacity(MAX_CONSTRAINTS),
            warm_keys: Vec::with_capacity(MAX_CONSTRAINTS),
            warm_lambda: Vec::with_capacity(MAX_CONSTRAINTS),
            patches: vec![PatchState::default(); n_pairs],
            patch_sliding: vec![false; n_pairs],
            body_v: vec![Twist::zeros(); nb],
            body_v_free: vec![Twist::zeros(); nb],
            body_f: vec![(Vector3::zeros(), Vector3::zeros()); nb],
            pair_reports,
            point_reports: Vec::with_capacity(MAX_CONSTRAINTS),
            stats: StepStats::default(),
        };
        sim.check_initial_overlap(file)?;
        Ok(sim)
    }

    fn check_initial_overlap(&mut self, file: &str) -> Result<(), SimError> {
        // Tolerance: 0.1 mm (a scene may place the tray exactly on the supports).
        const TOL: f64 = 1e-4;
        if let Some(arm) = self.arm.as_mut() {
            let q = arm.q;
            let _ = arm.free_velocity(self.dt_s, &ArmVec::zeros());
            arm.q = q;
        }
        self.update_geom_poses();
        for pi in 0..self.pairs.len() {
            let (a, b) = (self.pairs[pi].a, self.pairs[pi].b);
            contact_manifold(
                &mut self.np,
                &self.geoms[a].shape,
                &self.geoms[a].parry,
                &self.geom_poses[a],
                &self.geoms[b].shape,
                &self.geoms[b].parry,
                &self.geom_poses[b],
                self.params.margin,
                &mut self.manifold,
            );
            if let Some(p) = self.manifold.points().iter().min_by(|x, y| x.gap.total_cmp(&y.gap))
                && p.gap < -TOL
            {
                return Err(SimError::Interpenetration {
                    file: file.to_string(),
                    pair: self.pairs[pi].name.clone(),
                    what: format!("`{}` or `{}`", self.geoms[a].name, self.geoms[b].name),
                    depth_m: -p.gap,
                    x: p.p_b.x,
                    y: p.p_b.y,
                    z: p.p_b.z,
                });
            }
        }
        Ok(())
    }

    fn update_geom_poses(&mut self) {
        for (i, g) in self.geoms.iter().enumerate() {
            self.geom_poses[i] = match g.owner {
                Owner::Static => g.x_owner_geom,
                Owner::Body(k) => self.bodies[k].pose() * g.x_owner_geom,
                Owner::Link(l) => self.arm.as_ref().expect("link geom needs an arm").frame_poses[l] * g.x_owner_geom,
            };
        }
    }

    /// Advances the simulation by one control period `dt_s` with joint torques `tau_cmd` [N m]
    /// applied to the arm (ignored without an arm). Allocation-free.
    pub fn step(&mut self, tau_cmd: &[f64; NV]) -> &StepStats {
        let h = self.dt_s / self.substeps as f64;
        let tau = ArmVec::from_column_slice(tau_cmd);
        for i in 0..self.substeps {
            let t = self.time_s + i as f64 * h;
            self.substep(t, h, &tau);
        }
        self.steps += 1;
        self.time_s = self.steps as f64 * self.dt_s;
        &self.stats
    }

    fn substep(&mut self, t: f64, h: f64, tau: &ArmVec) {
        // 1. Contact-free velocities.
        let mut arm_v = ArmVec::zeros();
        let mut arm_v_free = ArmVec::zeros();
        if let Some(arm) = self.arm.as_mut() {
            arm_v_free = arm.free_velocity(h, tau);
            arm_v = arm_v_free;
        }
        for f in self.body_f.iter_mut() {
            *f = (Vector3::zeros(), Vector3::zeros());
        }
        let t_mid = t + 0.5 * h;
        for w in &self.wrenches {
            if t_mid >= w.t_start_s && t_mid < w.t_start_s + w.duration_s {
                let b = &self.bodies[w.body];
                let p = b.pose() * nalgebra::Point3::from(w.p_b_point);
                let r = p.coords - b.p_w_com;
                self.body_f[w.body].0 += w.force_w;
                self.body_f[w.body].1 += w.torque_w + r.cross(&w.force_w);
            }
        }
        for (k, b) in self.bodies.iter_mut().enumerate() {
            let (v, w) = b.free_velocity(h, &self.gravity, &self.body_f[k].0, &self.body_f[k].1);
            self.body_v_free[k] = Twist::new(v.x, v.y, v.z, w.x, w.y, w.z);
        }
        self.body_v.copy_from_slice(&self.body_v_free);
        // 2. Contacts and limits.
        self.update_geom_poses();
        self.build_constraints(h);
        // 3. Warm start.
        for c in self.constraints.iter_mut() {
            c.lambda = Vector3::zeros();
            if let Some(i) = self.warm_keys.iter().position(|k| *k == c.key) {
                c.lambda = self.warm_lambda[i];
            }
        }
        // 4. Solve.
        let st = solve(&mut self.constraints, &mut self.patches, &mut arm_v, &mut self.body_v, &self.params);
        if st.status == SolveStatus::MaxIterations {
            self.stats.unconverged_solves += 1;
        }
        self.stats.solve = st;
        self.warm_keys.clear();
        self.warm_lambda.clear();
        for c in &self.constraints {
            self.warm_keys.push(c.key);
            self.warm_lambda.push(c.lambda);
        }
        // 5. Integrate.
        if let Some(arm) = self.arm.as_mut() {
            arm.qdd = (arm_v - arm.v) / h;
            let _ = arm_v_free;
            arm.v = arm_v;
            arm.q += arm_v * h;
        }
        for (k, b) in self.bodies.iter_mut().enumerate() {
            let u = self.body_v[k];
            let uf = self.body_v_free[k];
            let v = u.fixed_rows::<3>(0).into_owned();
            let w = u.fixed_rows::<3>(3).into_owned();
            let dw = w - uf.fixed_rows::<3>(3);
            let inertia_w = b.inv_inertia_w.try_inverse().unwrap_or_else(Matrix3::zeros);
            let dl = inertia_w * dw;
            b.integrate(h, &v, &w, &dl);
        }
        self.report(h);
    }

    fn build_constraints(&mut self, h: f64) {
        self.constraints.clear();
        let margin = self.params.margin;
        // Joint limits.
        if let Some(arm) = self.arm.as_ref() {
            const LIMIT_MARGIN: f64 = 0.01;
            for i in 0..NV {
                // Speculative: a row is active when the stop could be reached within two steps.
                let reach = LIMIT_MARGIN + 2.0 * h * arm.v[i].abs();
                for (upper, gap) in [(false, arm.q[i] - arm.lower[i]), (true, arm.upper[i] - arm.q[i])] {
                    if gap < reach && self.constraints.len() < MAX_CONSTRAINTS {
                        let mut c = Constraint::empty();
                        c.kind = RowKind::Unilateral;
                        c.key = (u64::from(u16::MAX) << 32) | (2 * i + upper as usize) as u64;
                        c.pair = u16::MAX;
                        c.bias = bias(&self.params, gap, h);
                        c.has_arm = true;
                        c.j_arm[(0, i)] = if upper { -1.0 } else { 1.0 };
                        c.minv_jt_arm = arm.minv(&c.j_arm.transpose());
                        c.gap = gap;
                        c.finish();
                        self.constraints.push(c);
                    }
                }
            }
        }
        for pi in 0..self.pairs.len() {
            let (a, b, mu) = (self.pairs[pi].a, self.pairs[pi].b, self.pairs[pi].mu);
            // Broad phase: bounding spheres.
            let (ga, gb) = (&self.geoms[a], &self.geoms[b]);
            let ca = self.geom_poses[a] * nalgebra::Point3::from(ga.shape.bounding_center());
            let cb = self.geom_poses[b] * nalgebra::Point3::from(gb.shape.bounding_center());
            if (ca - cb).norm() > ga.shape.bounding_radius() + gb.shape.bounding_radius() + margin {
                continue;
            }
            contact_manifold(
                &mut self.np,
                &ga.shape,
                &ga.parry,
                &self.geom_poses[a],
                &gb.shape,
                &gb.parry,
                &self.geom_poses[b],
                margin,
                &mut self.manifold,
            );
            let (samples, weights) = self.manifold.samples();
            let is_patch = !samples.is_empty();
            if is_patch {
                let n = samples[0].n;
                self.patches[pi].set_geometry(samples.iter().zip(weights).map(|(p, w)| (p.p_a, *w)), n);
            }
            let normal_kind = if is_patch { RowKind::PatchNormal } else { RowKind::Contact };
            let points = self.manifold.points().iter().map(|mp| (mp, normal_kind, 1.0));
            let friction = samples.iter().zip(weights).map(|(mp, w)| (mp, RowKind::PatchFriction, *w));
            for (mp, kind, weight) in points.chain(friction) {
                if self.constraints.len() >= MAX_CONSTRAINTS {
                    self.stats.dropped_constraints += 1;
                    continue;
                }
                let mut c = Constraint::empty();
                c.kind = kind;
                c.mu = mu;
                c.weight = weight;
                c.key = ((pi as u64) << 32) | u64::from(mp.feature);
                c.pair = pi as u16;
                c.n = mp.n;
                (c.t1, c.t2) = tangents(&mp.n);
                c.p_a = mp.p_a;
                c.p_b = mp.p_b;
                c.gap = mp.gap;
                c.bias = if kind == RowKind::PatchFriction { 0.0 } else { bias(&self.params, mp.gap, h) };
                let d = SMatrix::<f64, 3, 3>::from_rows(&[c.n.transpose(), c.t1.transpose(), c.t2.transpose()]);
                for (owner, p, sign) in [(self.geoms[a].owner, mp.p_a, 1.0), (self.geoms[b].owner, mp.p_b, -1.0)] {
                    match owner {
                        Owner::Static => {}
                        Owner::Body(k) => {
                            let body = &self.bodies[k];
                            let r = p - body.p_w_com;
                            let mut j = SMatrix::<f64, 3, 6>::zeros();
                            let mut mj = SMatrix::<f64, 6, 3>::zeros();
                            for row in 0..3 {
                                let dir = d.row(row).transpose() * sign;
                                let rxd = r.cross(&dir);
                                let ang = body.inv_inertia_w * rxd;
                                for col in 0..3 {
                                    j[(row, col)] = dir[col];
                                    j[(row, 3 + col)] = rxd[col];
                                    mj[(col, row)] = dir[col] * body.inv_mass;
                                    mj[(3 + col, row)] = ang[col];
                                }
                            }
                            let slot = c.n_bodies;
                            c.bodies[slot] = BodyBlock { body: k, j, minv_jt: mj };
                            c.n_bodies += 1;
                        }
                        Owner::Link(l) => {
                            let arm = self.arm.as_ref().expect("link geom needs an arm");
                            let jl = arm.point_jacobian(l, &p);
                            c.j_arm += d * jl * sign;
                            c.has_arm = true;
                        }
                    }
                }
                if c.has_arm {
                    let arm = self.arm.as_ref().expect("arm");
                    c.minv_jt_arm = arm.minv(&c.j_arm.transpose());
                }
                c.finish();
                self.constraints.push(c);
            }
        }
    }

    fn report(&mut self, h: f64) {
        for r in self.pair_reports.iter_mut() {
            r.force_w = Vector3::zeros();
            r.torque_w = Vector3::zeros();
            r.active_points = 0;
            r.sliding_points = 0;
            r.min_gap = f64::INFINITY;
        }
        self.point_reports.clear();
        // A patch slides when every friction sample is on its bound.
        self.patch_sliding.fill(true);
        for c in &self.constraints {
            if c.kind == RowKind::PatchFriction {
                let bound = c.mu * c.share * self.patches[c.pair as usize].n_sum;
                let lt = (c.lambda.y * c.lambda.y + c.lambda.z * c.lambda.z).sqrt();
                if !(bound > 0.0 && lt >= bound * (1.0 - 1e-9)) {
                    self.patch_sliding[c.pair as usize] = false;
                }
            }
        }
        for c in &self.constraints {
            let has_normal = match c.kind {
                RowKind::Unilateral => continue,
                RowKind::Contact | RowKind::PatchNormal => true,
                RowKind::PatchFriction => false,
            };
            let f = (c.n * c.lambda.x + c.t1 * c.lambda.y + c.t2 * c.lambda.z) / h;
            let lt = (c.lambda.y * c.lambda.y + c.lambda.z * c.lambda.z).sqrt();
            let sliding = c.mu > 0.0
                && match c.kind {
                    RowKind::Contact => c.lambda.x > 0.0 && lt >= c.mu * c.lambda.x * (1.0 - 1e-9),
                    RowKind::PatchNormal => c.lambda.x > 0.0 && self.patch_sliding[c.pair as usize],
                    _ => {
                        let bound = c.mu * c.share * self.patches[c.pair as usize].n_sum;
                        bound > 0.0 && lt >= bound * (1.0 - 1e-9)
                    }
                };
            let r = &mut self.pair_reports[c.pair as usize];
            r.force_w += f;
            r.torque_w += c.p_a.cross(&f);
            r.min_gap = r.min_gap.min(c.gap);
            if has_normal && c.lambda.x > 0.0 {
                r.active_points += 1;
                if sliding {
                    r.sliding_points += 1;
                }
            }
            self.point_reports.push(ContactPointReport {
                pair: c.pair as usize,
                p_w: c.p_b,
                n_w: c.n,
                force_w: f,
                gap: c.gap,
                sliding,
            });
        }
    }

    // ---- accessors ----

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.time_s
    }
    /// Control period [s].
    pub fn dt(&self) -> f64 {
        self.dt_s
    }
    /// Substep [s]: `dt / substeps`, the grid on which wrenches act.
    pub fn substep_dt(&self) -> f64 {
        self.dt_s / self.substeps as f64
    }

    /// Makes room for `additional` wrenches added at run time by [`Sim::schedule_wrench`] (setup:
    /// allocates).
    pub fn reserve_wrenches(&mut self, additional: usize) {
        self.wrenches.reserve(additional);
    }
    /// Adds a wrench at run time (e.g. a push timed by task progress); it acts from the next step
    /// on as a scene perturbation does ([`ScheduledWrench`]). Allocation-free within the capacity
    /// reserved by [`Sim::reserve_wrenches`].
    pub fn schedule_wrench(&mut self, w: ScheduledWrench) {
        debug_assert!(w.body < self.bodies.len(), "wrench on body {} of {}", w.body, self.bodies.len());
        self.wrenches.push(w);
    }
    /// The scheduled wrenches: the scene's perturbations, then those added at run time.
    pub fn wrenches(&self) -> &[ScheduledWrench] {
        &self.wrenches
    }
    /// Joint positions [rad] (zeros without an arm).
    pub fn q(&self) -> [f64; NV] {
        self.arm.as_ref().map_or([0.0; NV], |a| a.q.into())
    }
    /// Joint velocities [rad/s].
    pub fn v(&self) -> [f64; NV] {
        self.arm.as_ref().map_or([0.0; NV], |a| a.v.into())
    }
    /// Measured joint torques [N m]: the torque applied in the last step (ideal torque sensors, no
    /// joint friction modelled).
    pub fn tau_measured(&self) -> [f64; NV] {
        self.arm.as_ref().map_or([0.0; NV], |a| a.tau.into())
    }
    /// Joint accelerations of the last step [rad/s^2].
    pub fn qdd(&self) -> [f64; NV] {
        self.arm.as_ref().map_or([0.0; NV], |a| a.qdd.into())
    }
    /// World pose of the EE frame (`ee_disk`), if there is an arm.
    pub fn ee_pose(&mut self) -> Option<Isometry3<f64>> {
        self.arm.as_mut().map(|a| a.ee_pose())
    }
    /// Sets the arm state (e.g. for tests); velocities in rad/s.
    pub fn set_arm_state(&mut self, q: &[f64; NV], v: &[f64; NV]) {
        if let Some(a) = self.arm.as_mut() {
            a.q = ArmVec::from_column_slice(q);
            a.v = ArmVec::from_column_slice(v);
        }
    }
    /// The arm's model, if any.
    pub fn model(&self) -> Option<&palmflow_model::Model> {
        self.arm.as_ref().map(|a| &a.model)
    }

    /// Index of the free body called `name`.
    pub fn body_id(&self, name: &str) -> Option<usize> {
        self.body_names.iter().position(|n| n == name)
    }
    /// World pose of free body `k`'s frame.
    pub fn body_pose(&self, k: usize) -> Isometry3<f64> {
        self.bodies[k].pose()
    }
    /// Velocity of body `k`'s frame origin and its angular velocity (world): `(linear, angular)`.
    pub fn body_twist(&self, k: usize) -> (Vector3<f64>, Vector3<f64>) {
        (self.bodies[k].v_w_origin(), self.bodies[k].omega_w())
    }
    /// COM position [m, world] of body `k`.
    pub fn body_com(&self, k: usize) -> Vector3<f64> {
        self.bodies[k].p_w_com
    }
    /// COM velocity [m/s, world] of body `k` (its linear momentum is `body_mass(k).mass` times it).
    pub fn body_com_velocity(&self, k: usize) -> Vector3<f64> {
        self.bodies[k].v_w_com
    }
    /// Kinetic energy [J] and angular momentum about the COM [world] of body `k`.
    pub fn body_energy_momentum(&self, k: usize) -> (f64, Vector3<f64>) {
        (self.bodies[k].kinetic_energy(), self.bodies[k].angular_momentum_w())
    }
    /// Mass properties of body `k` (payloads included).
    pub fn body_mass(&self, k: usize) -> &MassProperties {
        &self.bodies[k].props
    }
    /// Tray pose (body named `tray`), or body 0.
    pub fn tray_pose(&self) -> Isometry3<f64> {
        self.body_pose(self.body_id("tray").unwrap_or(0))
    }
    /// Tray twist `(linear velocity of its frame origin, angular velocity)`, world.
    pub fn tray_twist(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.body_twist(self.body_id("tray").unwrap_or(0))
    }
    /// Contact forces per pair in the last step.
    pub fn contact_pairs(&self) -> &[PairReport] {
        &self.pair_reports
    }
    /// Report of the pair called `name`.
    pub fn pair(&self, name: &str) -> Option<&PairReport> {
        self.pair_reports.iter().find(|p| p.name == name)
    }
    /// Contact points of the last step, a face-face patch's friction samples included (purely
    /// tangential forces).
    pub fn contact_points(&self) -> &[ContactPointReport] {
        &self.point_reports
    }
    /// The impulse solver's parameters (may be changed between steps).
    pub fn solver_params_mut(&mut self) -> &mut SolverParams {
        &mut self.params
    }
    /// Solver statistics.
    pub fn stats(&self) -> &StepStats {
        &self.stats
    }
    /// The geoms (for renderers and plots).
    pub fn geoms(&self) -> &[Geom] {
        &self.geoms
    }
    /// World pose of geom `i` at the start of the last step.
    pub fn geom_pose(&self, i: usize) -> Isometry3<f64> {
        self.geom_poses[i]
    }
}
