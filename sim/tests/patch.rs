//! Closed-form tests of a face-face patch's friction: twisting limit of a uniform disc patch
//! (`2/3 mu N R`) and of the tray on the supports' strips, translational limit `mu N`, normal force.
//!
//! The oracles are integrals of `mu p |x - c|` over the contact regions under uniform pressure,
//! computed here (closed form in one direction, Simpson in the other), sharing no code with the sim.

mod common;
use common::*;
use nalgebra::{Isometry3, Vector3};
use palmflow_sim::{ContactPair, Geom, MassProperties, Owner, ScheduledWrench, Shape, Sim};

/// The palm: the EE disk of the paper, radius 0.0725 m, fixed, top face at z = 0.005.
const PALM_R: f64 = 0.0725;

fn flat_tray_mass() -> MassProperties {
    let mut m = tray_mass();
    m.p_b_com = Vector3::zeros();
    m
}

/// The tray resting flat and centred on a fixed palm (no other contact), friction `mu`.
fn tray_on_palm(mu: f64, wrenches: Vec<ScheduledWrench>) -> Sim {
    let palm = Shape::Cylinder { radius: PALM_R, half_height: 0.005 };
    let geoms = vec![
        Geom::new("tray", tray_shape(), Owner::Body(0), Isometry3::identity()),
        Geom::new("palm", palm, Owner::Static, Isometry3::identity()),
    ];
    let pairs = vec![ContactPair { name: "tray/palm".into(), a: 0, b: 1, mu }];
    let x = Isometry3::translation(0.0, 0.0, 0.005 + 0.5 * TRAY_H);
    let mut cfg = config(vec![body("tray", flat_tray_mass(), x, Vector3::zeros())], geoms, pairs);
    cfg.wrenches = wrenches;
    Sim::new(cfg).expect("valid")
}

/// The tray centred over the supports' middle (x = 0.8), so both chords are symmetric about it.
fn tray_on_strips(mu: f64, wrenches: Vec<ScheduledWrench>) -> Sim {
    let mut geoms = vec![Geom::new("tray", tray_shape(), Owner::Body(0), Isometry3::identity())];
    geoms.extend(supports());
    let pairs = vec![
        ContactPair { name: "tray/support_left".into(), a: 0, b: 1, mu },
        ContactPair { name: "tray/support_right".into(), a: 0, b: 2, mu },
    ];
    let x = Isometry3::translation(0.8, 0.0, 0.485);
    let mut cfg = config(vec![body("tray", flat_tray_mass(), x, Vector3::zeros())], geoms, pairs);
    cfg.wrenches = wrenches;
    Sim::new(cfg).expect("valid")
}

/// A staircase from `0.5 limit` up in steps of `0.005 limit` every 20 ms, of torque about z
/// (`torque`) or of force along x at the COM.
fn staircase(limit: f64, torque: bool) -> Vec<ScheduledWrench> {
    let level = |k: usize| if k == 0 { 0.5 * limit } else { 0.005 * limit };
    (0..161)
        .map(|k| {
            let v = Vector3::new(if torque { 0.0 } else { level(k) }, 0.0, if torque { level(k) } else { 0.0 });
            ScheduledWrench {
                body: 0,
                t_start_s: 0.05 + 0.02 * k as f64,
                duration_s: 100.0,
                force_w: if torque { Vector3::zeros() } else { v },
                torque_w: if torque { v } else { Vector3::zeros() },
                p_b_point: Vector3::zeros(),
            }
        })
        .collect()
}

/// Runs the staircase; returns the applied level [N m or N] when the tray started to move
/// (rotation rate [rad/s] or speed [m/s] above 1e-4), after checking that it had stuck before:
/// moved less than 1e-5 m or rad in all. (Sticking is exact up to the solver's tolerance, 1e-7 m/s
/// of velocity correction per sweep; close to the limit the Gauss-Seidel sweeps converge slowly and
/// stop with a creep of up to ~1e-5 rad/s.)
fn onset(mut sim: Sim, limit: f64, torque: bool) -> f64 {
    let p0 = sim.tray_pose();
    let steps = ((0.05 + 0.02 * 161.0) / sim.dt()) as usize;
    for _ in 0..steps {
        sim.step(&NO_TORQUE);
        let (v, w) = sim.tray_twist();
        let rate = if torque { w.z.abs() } else { v.x.abs() };
        if rate > 1e-4 {
            // The level of the last substep: wrenches active at its midpoint.
            let t_mid = sim.time() - 0.5 * sim.dt();
            let k = ((t_mid - 0.05) / 0.02).floor() as usize;
            println!(
                "  stuck until then: moved {:.2e} m, turned {:.2e} rad",
                moved_by(&sim, &p0),
                turned_by(&sim, &p0)
            );
            return 0.5 * limit + 0.005 * limit * k as f64;
        }
        let (moved, turned) = (moved_by(&sim, &p0), turned_by(&sim, &p0));
        assert!(moved < 1e-5 && turned < 1e-5, "crept before the onset: {moved:.3e} m, {turned:.3e} rad");
    }
    panic!("never moved up to {} x the limit", 0.5 + 0.005 * 160.0);
}

fn moved_by(sim: &Sim, p0: &Isometry3<f64>) -> f64 {
    (sim.tray_pose().translation.vector - p0.translation.vector).norm()
}

fn turned_by(sim: &Sim, p0: &Isometry3<f64>) -> f64 {
    2.0 * (sim.tray_pose().rotation * p0.rotation.inverse()).imag().norm()
}

/// Twisting (`torque`) or pushing friction measured from the acceleration under a constant
/// `factor x limit` wrench: `tau - I_zz alpha` or `F - m a`.
fn sliding_friction(make: impl Fn(Vec<ScheduledWrench>) -> Sim, limit: f64, torque: bool, factor: f64) -> f64 {
    let v = Vector3::new(if torque { 0.0 } else { factor * limit }, 0.0, if torque { factor * limit } else { 0.0 });
    let w = ScheduledWrench {
        body: 0,
        t_start_s: 0.0,
        duration_s: 100.0,
        force_w: if torque { Vector3::zeros() } else { v },
        torque_w: if torque { v } else { Vector3::zeros() },
        p_b_point: Vector3::zeros(),
    };
    let mut sim = make(vec![w]);
    // 10 ms to settle, then 0.1 s of constant acceleration.
    for _ in 0..10 {
        sim.step(&NO_TORQUE);
    }
    let rate = |s: &Sim| if torque { s.tray_twist().1.z } else { s.tray_twist().0.x };
    let (r0, t0) = (rate(&sim), sim.time());
    for _ in 0..100 {
        sim.step(&NO_TORQUE);
    }
    let acc = (rate(&sim) - r0) / (sim.time() - t0);
    let m = sim.body_mass(0);
    let inertia = if torque { m.inertia_com_b[(2, 2)] } else { m.mass };
    factor * limit - inertia * acc
}

#[test]
fn a_disc_patch_twists_at_two_thirds_mu_n_r_and_sticks_before() {
    let mu = 0.5;
    let n = 1.0 * G;
    let limit = 2.0 / 3.0 * mu * n * PALM_R;
    let measured = onset(tray_on_palm(mu, staircase(limit, true)), limit, true);
    println!("palm: twisting onset {measured:.5} N m, 2/3 mu N R = {limit:.5} N m");
    assert!((measured / limit - 1.0).abs() < 0.05, "onset {measured}, closed form {limit}");
    // The discretisation is exact for a centred disc: the friction while twisting.
    for factor in [1.2, 2.0] {
        let f = sliding_friction(|w| tray_on_palm(mu, w), limit, true, factor);
        println!("palm: twisting friction at {factor} x the limit {f:.5} N m");
        assert!((f / limit - 1.0).abs() < 0.01, "twisting friction {f}, closed form {limit}");
    }
}

#[test]
fn the_disc_patch_keeps_translational_friction_mu_n_and_the_weight() {
    let mu = 0.5;
    let n = 1.0 * G;
    let limit = mu * n;
    // At rest: the normal force is the weight, no friction.
    let mut sim = tray_on_palm(mu, vec![]);
    for _ in 0..1000 {
        sim.step(&NO_TORQUE);
    }
    let f = sim.pair("tray/palm").unwrap().force_w;
    println!("palm at rest: contact force {f:?}");
    // Within the solver tolerance (1e-7 m/s over a 1 ms step: ~1e-4 N on a 1 kg tray).
    assert!((f.z - n).abs() < 1e-5 * n && f.xy().norm() < 1e-5 * n, "{f:?}");
    let measured = onset(tray_on_palm(mu, staircase(limit, false)), limit, false);
    println!("palm: sliding onset {measured:.5} N, mu N = {limit:.5} N");
    assert!((measured / limit - 1.0).abs() < 0.01, "onset {measured}, closed form {limit}");
    let f = sliding_friction(|w| tray_on_palm(mu, w), limit, false, 1.5);
    assert!((f / limit - 1.0).abs() < 1e-3, "sliding friction {f}, closed form {limit}");
}

/// `int_{-l}^{l} sqrt(x^2 + y^2) dx`.
fn line_moment(l: f64, y: f64) -> f64 {
    let r = (l * l + y * y).sqrt();
    l * r + y * y * (l / y.abs()).asinh()
}

/// Mean distance from the tray centre over one support's contact region (the strip
/// `y in [0.14, 0.16]` cut by the tray disc of radius `TRAY_R`, chords symmetric about the centre):
/// `int int sqrt(x^2 + y^2) dA / A`, Simpson in y.
fn strip_mean_distance() -> f64 {
    let (y0, y1, n) = (0.14, 0.16, 2000);
    let h = (y1 - y0) / n as f64;
    let (mut moment, mut area) = (0.0, 0.0);
    for i in 0..=n {
        let y: f64 = y0 + h * i as f64;
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let l = (TRAY_R * TRAY_R - y * y).sqrt();
        moment += w * line_moment(l, y);
        area += w * 2.0 * l;
    }
    moment / area
}

/// Cells per row of the sim's rectangle sampling (`palmflow_sim::manifold::ROW_SAMPLES`).
const CELLS: usize = 4;

/// The same for the sim's discretisation of that region: two rows at the strip's quarter widths,
/// each clipped to the disc and cut into `CELLS` equal cells sampled at their midpoints, weighted by
/// area.
fn strip_mean_distance_discrete() -> f64 {
    let (mut moment, mut area) = (0.0, 0.0);
    for y in [0.145f64, 0.155] {
        let l = (TRAY_R * TRAY_R - y * y).sqrt();
        for i in 0..CELLS {
            let x = -l + (i as f64 + 0.5) * 2.0 * l / CELLS as f64;
            moment += 2.0 * l / CELLS as f64 * (x * x + y * y).sqrt();
            area += 2.0 * l / CELLS as f64;
        }
    }
    moment / area
}

#[test]
fn the_tray_twists_on_the_support_strips_at_the_closed_form_limit() {
    let mu = 0.18;
    let n = 1.0 * G;
    // Uniform pressure on both strips (N/2 each, by symmetry).
    let limit = mu * n * strip_mean_distance();
    let discrete = mu * n * strip_mean_distance_discrete();
    // A line of length L under uniform pressure about its midpoint: mu N L/4; the discretisation
    // of the strips is within 1 % of the continuum.
    let l = 0.3;
    assert!((line_moment(l / 2.0, 1e-12) / l - l / 4.0).abs() < 1e-9);
    assert!((discrete / limit - 1.0).abs() < 1e-2, "discrete {discrete}, continuum {limit}");
    let measured = onset(tray_on_strips(mu, staircase(limit, true)), limit, true);
    println!("strips: twisting onset {measured:.5} N m, closed form {limit:.5} N m (discrete {discrete:.5})");
    assert!((measured / limit - 1.0).abs() < 0.05, "onset {measured}, closed form {limit}");
    let f = sliding_friction(|w| tray_on_strips(mu, w), limit, true, 1.5);
    println!("strips: twisting friction {f:.5} N m");
    assert!((f / discrete - 1.0).abs() < 0.01, "twisting friction {f}, discretisation {discrete}");
    // Translation: mu N, and the weight on the supports.
    let mut sim = tray_on_strips(mu, vec![]);
    for _ in 0..1000 {
        sim.step(&NO_TORQUE);
    }
    let fz: f64 = sim.contact_pairs().iter().map(|p| p.force_w.z).sum();
    assert!((fz - n).abs() < 1e-5 * n, "{fz}");
    let f = sliding_friction(|w| tray_on_strips(mu, w), mu * n, false, 1.5);
    assert!((f / (mu * n) - 1.0).abs() < 1e-3, "sliding friction {f}, closed form {}", mu * n);
}
