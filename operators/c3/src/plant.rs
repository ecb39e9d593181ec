//! The bodies of the simple model (paper IV-A): the EE disk as a point mass, and the object
//! ([`ObjectModel`]). Built once (from a scene file by [`crate::scene_file`], or the paper's
//! values by `Default`); the LCS factory and the dynamics take it by reference.

use crate::error::C3Error;
use crate::object::ObjectModel;

/// The EE disk as the LCS sees it: a point mass in 3-D translation with a flat palm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EeModel {
    /// Mass, kg (> 0). Paper Table II: 0.37.
    pub mass: f64,
    /// Disk radius, m (> 0): the rim contact spheres sit on it. Table II: 0.0725.
    pub radius: f64,
    /// Height of the palm (top face) above the EE origin (disk centre), m. 0.005 (half the
    /// 0.01 m thickness).
    pub palm_offset: f64,
}

impl EeModel {
    /// The paper's disk (Table II): 0.37 kg, radius 0.0725 m, 0.01 m thick (palm 0.005 m above
    /// the centre). The same as `models/panda_with_disk.urdf`'s `ee_disk`.
    pub fn paper_disk() -> EeModel {
        EeModel { mass: 0.37, radius: 0.0725, palm_offset: 0.005 }
    }

    /// Checks every field (finite; mass and radius > 0).
    pub fn validate(&self, what: &str) -> Result<(), C3Error> {
        for (field, v, positive) in
            [("mass", self.mass, true), ("radius", self.radius, true), ("palm_offset", self.palm_offset, false)]
        {
            if !v.is_finite() || (positive && v <= 0.0) {
                return Err(C3Error::Model {
                    what: what.into(),
                    field: field.into(),
                    rule: if positive { "must be a finite number > 0" } else { "must be finite" }.into(),
                    value: format!("{v}"),
                });
            }
        }
        Ok(())
    }
}

impl Default for EeModel {
    /// [`EeModel::paper_disk`].
    fn default() -> Self {
        EeModel::paper_disk()
    }
}

/// The simple model's bodies: EE and object. `Default` is the paper's (Table II, uniform tray).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantModel {
    pub ee: EeModel,
    pub object: ObjectModel,
}

impl PlantModel {
    /// Checks both bodies.
    pub fn validate(&self) -> Result<(), C3Error> {
        self.ee.validate("EE model")?;
        self.object.validate("object model")
    }
}
