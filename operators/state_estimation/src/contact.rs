//! Can the palm touch the tray? The geometric precondition of the "tray moves with the palm" mode.
//!
//! The palm is the top face of the EE disk (`models/panda_with_disk.urdf`, link `ee_disk`: a
//! cylinder of radius 0.0725 m and thickness 0.01 m centred on the frame origin, axis z); the tray
//! is a cylinder of radius 0.228 m and height 0.022 m centred on its frame origin, axis z
//! (`models/tray.urdf`). With `c` the centre of the palm's top face, `n` the tray's z axis and
//! `p` the tray origin (all world):
//!
//! ```text
//! gap   = -n . (c - p) - tray_bottom_m                  (palm top below the tray's bottom face: > 0)
//! reach = |(c - p) - n (n . (c - p))|                   (palm centre from the tray's axis)
//! contact possible  <=>  |gap| <= gap_tolerance_m  and  reach <= tray_radius_m + palm_radius_m
//! ```

use crate::EeState;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Palm and tray dimensions (m), and how close counts as touching.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactGeometry {
    /// Palm (top face of the EE disk) above the EE origin along EE z, m. Default 0.005 (half the
    /// disk's 0.01 m thickness).
    pub palm_top_m: f64,
    /// Palm radius, m. Default 0.0725.
    pub palm_radius_m: f64,
    /// Tray bottom face below the tray origin along tray z, m. Default 0.011 (half the tray's
    /// 0.022 m height).
    pub tray_bottom_m: f64,
    /// Tray radius, m. Default 0.228.
    pub tray_radius_m: f64,
    /// Largest |gap| between palm and tray bottom still taken as contact, m: covers the pose
    /// measurement's error and the tray's tilt over the palm. Default 0.01.
    pub gap_tolerance_m: f64,
}

impl Default for ContactGeometry {
    fn default() -> Self {
        Self {
            palm_top_m: 0.005,
            palm_radius_m: 0.0725,
            tray_bottom_m: 0.011,
            tray_radius_m: 0.228,
            gap_tolerance_m: 0.01,
        }
    }
}

impl ContactGeometry {
    /// Every field with the rule it breaks (all must be finite and > 0).
    pub(crate) fn issues(&self) -> impl Iterator<Item = (&'static str, f64)> {
        [
            ("contact.palm_top_m", self.palm_top_m),
            ("contact.palm_radius_m", self.palm_radius_m),
            ("contact.tray_bottom_m", self.tray_bottom_m),
            ("contact.tray_radius_m", self.tray_radius_m),
            ("contact.gap_tolerance_m", self.gap_tolerance_m),
        ]
        .into_iter()
        .filter(|(_, v)| !(v.is_finite() && *v > 0.0))
    }

    /// Gap (m, positive when apart) and reach (m) of the palm against the tray at `p_w_tray`,
    /// `r_w_tray`.
    pub fn gap_and_reach(&self, ee: &EeState, p_w_tray: &Vector3<f64>, r_w_tray: &UnitQuaternion<f64>) -> (f64, f64) {
        let c = ee.p + ee.r * Vector3::new(0.0, 0.0, self.palm_top_m);
        let n = r_w_tray * Vector3::z();
        let d = c - p_w_tray;
        let along = n.dot(&d);
        (-along - self.tray_bottom_m, (d - n * along).norm())
    }

    /// True when the palm can be touching the tray (the rule in the module doc).
    pub fn can_touch(&self, ee: &EeState, p_w_tray: &Vector3<f64>, r_w_tray: &UnitQuaternion<f64>) -> bool {
        let (gap, reach) = self.gap_and_reach(ee, p_w_tray, r_w_tray);
        gap.abs() <= self.gap_tolerance_m && reach <= self.tray_radius_m + self.palm_radius_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_palm_under_flat_tray() {
        let g = ContactGeometry::default();
        let ee =
            |p: Vector3<f64>| EeState { p, r: UnitQuaternion::identity(), v: Vector3::zeros(), w: Vector3::zeros() };
        let tray = Vector3::new(0.7, 0.0, 0.485);
        let id = UnitQuaternion::identity();
        // Touching: palm top at z = 0.474 (the tray's bottom face), 0.15 m off the tray's axis.
        let (gap, reach) = g.gap_and_reach(&ee(Vector3::new(0.55, 0.0, 0.469)), &tray, &id);
        assert!(gap.abs() < 1e-12 && (reach - 0.15).abs() < 1e-12, "{gap} {reach}");
        assert!(g.can_touch(&ee(Vector3::new(0.55, 0.0, 0.469)), &tray, &id));
        assert!(!g.can_touch(&ee(Vector3::new(0.55, 0.0, 0.45)), &tray, &id), "19 mm below");
        assert!(!g.can_touch(&ee(Vector3::new(0.35, 0.0, 0.469)), &tray, &id), "beside the tray");
        // A tray turned upside down has its "bottom" face at the top.
        let flipped = UnitQuaternion::from_scaled_axis(Vector3::x() * std::f64::consts::PI);
        assert!(!g.can_touch(&ee(Vector3::new(0.55, 0.0, 0.469)), &tray, &flipped));
    }
}
