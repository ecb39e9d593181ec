//! Shared helpers of the integration tests: a seeded RNG and the models under test.
#![allow(dead_code)]

use std::path::PathBuf;

use palmflow_model::Model;

/// SplitMix64: a tiny deterministic generator (Steele, Lea, Flood 2014).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    pub fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }

    /// A configuration within the model's position limits (continuous joints in [-pi, pi]).
    pub fn configuration(&mut self, model: &Model) -> Vec<f64> {
        let l = model.limits();
        (0..model.nq())
            .map(|i| {
                let (lo, hi) = (l.lower[i].max(-std::f64::consts::PI), l.upper[i].min(std::f64::consts::PI));
                self.uniform(lo, hi)
            })
            .collect()
    }
}

pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

pub fn panda() -> Model {
    Model::from_urdf_file(&models_dir().join("panda_arm.urdf")).unwrap()
}

pub fn panda_with_disk() -> Model {
    Model::from_urdf_file(&models_dir().join("panda_with_disk.urdf")).unwrap()
}

/// A branched tree exercising every supported joint kind, unaligned axes, rotated joint
/// origins, off-diagonal inertias and fixed joints (a welded mass and a welded branch root).
pub const BRANCHED_URDF: &str = r#"<?xml version="1.0"?>
<robot name="branched">
  <link name="base"/>
  <link name="plinth">
    <inertial><origin xyz="0 0 0.05"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="l1">
    <inertial><origin xyz="0.02 -0.01 0.1" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.1 0.0 0.02"/><mass value="0.8"/>
      <inertia ixx="0.004" ixy="0" ixz="0.0005" iyy="0.006" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="l2_tip">
    <inertial><origin xyz="0.0 0.03 0.0"/><mass value="0.3"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0006"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="-0.05 0.04 0.08" rpy="-0.4 0.0 0.9"/><mass value="1.1"/>
      <inertia ixx="0.012" ixy="-0.001" ixz="0" iyy="0.009" iyz="0.0008" izz="0.011"/></inertial>
  </link>
  <link name="l4">
    <inertial><origin xyz="0.0 0.0 0.12"/><mass value="0.6"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.0035" iyz="0" izz="0.001"/></inertial>
  </link>
  <link name="l5">
    <inertial><origin xyz="0.03 0.02 0.01"/><mass value="0.4"/>
      <inertia ixx="0.0008" ixy="0.0001" ixz="0" iyy="0.0009" iyz="0" izz="0.0007"/></inertial>
  </link>
  <joint name="weld_plinth" type="fixed">
    <origin xyz="0.1 0 0.2" rpy="0 0 0.5"/><parent link="base"/><child link="plinth"/>
  </joint>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.1"/><parent link="plinth"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>
  </joint>
  <joint name="j2" type="prismatic">
    <origin xyz="0.1 0.05 0.2" rpy="0.3 -0.2 0.1"/><parent link="l1"/><child link="l2"/>
    <axis xyz="1 1 0"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <joint name="weld_tip" type="fixed">
    <origin xyz="0.2 0 0" rpy="0.5 0 0"/><parent link="l2"/><child link="l2_tip"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="0.05 0.1 0" rpy="0 0.7 0"/><parent link="l2_tip"/><child link="l5"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="3"/>
  </joint>
  <joint name="j3" type="continuous">
    <origin xyz="-0.1 0 0.25" rpy="-0.6 0.1 1.2"/><parent link="l1"/><child link="l3"/>
    <axis xyz="0.3 -0.5 0.8"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0 0.02 0.2"/><parent link="l3"/><child link="l4"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="2"/>
  </joint>
</robot>
"#;

pub fn branched() -> Model {
    Model::from_urdf_str(BRANCHED_URDF).unwrap()
}
