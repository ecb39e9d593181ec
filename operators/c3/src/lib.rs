//! palmflow-c3: C3 (complementary consensus control, Aydinoglu et al.) contact-implicit MPC for
//! the palm/tray task of "Dynamic On-Palm Manipulation via Controlled Sliding" (Yang & Posa).
//!
//! The plant is the discrete linear complementarity system ([`Lcs`], built by [`LcsFactory`] at
//! the measured state `x*` of the simple model: EE point mass driven by the force `u`, free tray,
//! static supports or wall; Anitescu model, 4-ray friction pyramids, parry3d distances). The
//! bodies' masses, inertia and contact sizes are a [`PlantModel`] ([`EeModel`] + [`ObjectModel`]:
//! tray and modelled payloads, COM possibly off the tray frame origin), read from a simulator
//! scene file and its URDFs ([`scene_file`]) or the paper's values (`Default`):
//!
//! ```text
//! x_{k+1} = A x_k + B u_k + D lambda_k + d,   0 <= lambda_k  _|_  E x_k + F lambda_k + H u_k + c >= 0
//! ```
//! `x: 19 = [p_ee, q_tray (w x y z), p_tray, v_ee, w_tray, v_tray]`, `u: 3`, `lambda: 4 n_contacts`.
//! C3 approximately solves
//!
//! ```text
//! min  sum_{k=0}^{N} |x_k - x_des|^2_Q + sum_{k<N} |u_k - u_prev_k|^2_R
//! s.t. LCS,  x_0 = x0,  u_min <= u_k <= u_max,  q_ee_min <= p_ee,k <= q_ee_max (k = 1..N-1)
//! ```
//! by ADMM ([`admm`]): a QP over the horizon without complementarity ([`qp`]; fast backend
//! [`riccati`] = Riccati recursion + exact dual active set, oracle backend clarabel), and a
//! per-knot projection onto complementarity ([`projection`]: the paper's big-M MIQP by exact
//! branch-and-bound, or the closed-form C3+ projection). [`C3Controller`] adds the paper's
//! latency compensation and returns a [`Plan`]: states from the final QP, EE forces `u` and
//! contact forces from the last projection, knot `k` at `t_state + tau_bar + k dt`.
//! Parameters ([`C3Params`]) are the paper's Table III/IV terms, read from YAML.
//!
//! Bad input is a [`C3Error`]; algorithm outcomes are [`SolveStatus`] in the plan (the plan never
//! holds NaN). A warm [`C3Controller::step`] with C3+ and the Riccati backend allocates nothing.

// Index loops mirror the matrix formulas of the numerical kernels.
#![allow(clippy::needless_range_loop)]

pub mod admm;
pub mod controller;
pub mod dual_qp;
pub mod dynamics;
pub mod error;
pub mod geometry;
pub mod lcs;
pub mod linalg;
mod miqp;
pub mod object;
#[cfg(feature = "operator")]
pub mod operator;
pub mod params;
pub mod plant;
pub mod projection;
pub mod qp;
pub mod riccati;
pub mod scene;
pub mod scene_file;

pub use admm::SolveStatus;
pub use controller::{C3Controller, Plan};
pub use error::C3Error;
pub use lcs::{Lcs, LcsFactory};
pub use object::{ObjectModel, Payload};
pub use params::C3Params;
pub use plant::{EeModel, PlantModel};
pub use scene::{Scene, SceneKind};
pub use scene_file::TrayInertia;
