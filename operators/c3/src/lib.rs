//! palmflow-c3: C3 (complementary consensus control, Aydinoglu et al.) contact-implicit MPC for
//! the palm/tray task of "Dynamic On-Palm Manipulation via Controlled Sliding".
//!
//! (crate doc completed below as modules land)

pub mod admm;
pub mod controller;
pub mod dual_qp;
pub mod dynamics;
pub mod error;
pub mod geometry;
pub mod lcs;
pub mod linalg;
pub mod params;
pub mod projection;
pub mod qp;
pub mod riccati;
pub mod scene;
pub mod target;

pub use error::C3Error;
pub use lcs::{Lcs, LcsFactory};
pub use scene::{Scene, SceneKind};
pub use admm::SolveStatus;
pub use controller::{C3Controller, Plan};
pub use params::C3Params;
