use crate::impl_message;

/// Dimension of the LCS state.
pub const LCS_STATE_DIM: usize = lcs::NX;

/// The LCS state's layout, written once: the paper appendix's
/// `[p_ee(3), q_tray(4: w x y z), p_tray(3), v_ee(3), w_tray(3), v_tray(3)]` (m, unit
/// quaternion, m, m/s, rad/s, m/s; world frame). Index ranges here; named access through
/// [`LcsParts`].
pub mod lcs {
    use std::ops::Range;
    /// EE (palm centre) position.
    pub const P_EE: Range<usize> = 0..3;
    /// Tray orientation, w x y z.
    pub const Q_TRAY: Range<usize> = 3..7;
    /// Tray frame origin position.
    pub const P_TRAY: Range<usize> = 7..10;
    /// EE linear velocity.
    pub const V_EE: Range<usize> = 10..13;
    /// Tray angular velocity.
    pub const W_TRAY: Range<usize> = 13..16;
    /// Tray linear velocity.
    pub const V_TRAY: Range<usize> = 16..19;
    /// Dimension.
    pub const NX: usize = 19;
}

fn get<const N: usize>(x: &[f64; lcs::NX], r: std::ops::Range<usize>) -> [f64; N] {
    let mut out = [0.0; N];
    out.copy_from_slice(&x[r]);
    out
}

/// Named parts of an LCS state vector (layout [`lcs`]).
pub trait LcsParts {
    fn p_ee(&self) -> [f64; 3];
    fn q_tray_wxyz(&self) -> [f64; 4];
    fn p_tray(&self) -> [f64; 3];
    fn v_ee(&self) -> [f64; 3];
    fn w_tray(&self) -> [f64; 3];
    fn v_tray(&self) -> [f64; 3];
    fn set_p_ee(&mut self, v: [f64; 3]);
    fn set_q_tray_wxyz(&mut self, q: [f64; 4]);
    fn set_p_tray(&mut self, v: [f64; 3]);
    fn set_v_ee(&mut self, v: [f64; 3]);
    fn set_w_tray(&mut self, v: [f64; 3]);
    fn set_v_tray(&mut self, v: [f64; 3]);
}

impl LcsParts for [f64; lcs::NX] {
    fn p_ee(&self) -> [f64; 3] {
        get(self, lcs::P_EE)
    }
    fn q_tray_wxyz(&self) -> [f64; 4] {
        get(self, lcs::Q_TRAY)
    }
    fn p_tray(&self) -> [f64; 3] {
        get(self, lcs::P_TRAY)
    }
    fn v_ee(&self) -> [f64; 3] {
        get(self, lcs::V_EE)
    }
    fn w_tray(&self) -> [f64; 3] {
        get(self, lcs::W_TRAY)
    }
    fn v_tray(&self) -> [f64; 3] {
        get(self, lcs::V_TRAY)
    }
    fn set_p_ee(&mut self, v: [f64; 3]) {
        self[lcs::P_EE].copy_from_slice(&v);
    }
    fn set_q_tray_wxyz(&mut self, q: [f64; 4]) {
        self[lcs::Q_TRAY].copy_from_slice(&q);
    }
    fn set_p_tray(&mut self, v: [f64; 3]) {
        self[lcs::P_TRAY].copy_from_slice(&v);
    }
    fn set_v_ee(&mut self, v: [f64; 3]) {
        self[lcs::V_EE].copy_from_slice(&v);
    }
    fn set_w_tray(&mut self, v: [f64; 3]) {
        self[lcs::W_TRAY].copy_from_slice(&v);
    }
    fn set_v_tray(&mut self, v: [f64; 3]) {
        self[lcs::V_TRAY].copy_from_slice(&v);
    }
}

/// State of the LCS of the paper's appendix (layout [`lcs`]).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct LcsState {
    /// Time of the joint state it was estimated from, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// The 19-dimensional state.
    pub x: [f64; LCS_STATE_DIM],
    /// Age of the tray part of `x` at `stamp_ns`: time since the capture of the last tray pose
    /// the estimator accepted, s (0 for an oracle's state). The task stops a run whose tray has
    /// not been seen for its `max_tray_age_s`; between poses the tray is extrapolated.
    pub tray_age_s: f64,
}
impl_message!(LcsState, "palmflow/LcsState/2", seq);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_tile_the_state_in_order() {
        let ranges = [lcs::P_EE, lcs::Q_TRAY, lcs::P_TRAY, lcs::V_EE, lcs::W_TRAY, lcs::V_TRAY];
        assert_eq!(ranges[0].start, 0);
        assert!(ranges.windows(2).all(|w| w[0].end == w[1].start));
        assert_eq!(ranges[5].end, lcs::NX);
        let mut x = [0.0; lcs::NX];
        x.set_p_ee([1.0, 2.0, 3.0]);
        x.set_q_tray_wxyz([4.0, 5.0, 6.0, 7.0]);
        x.set_p_tray([8.0, 9.0, 10.0]);
        x.set_v_ee([11.0, 12.0, 13.0]);
        x.set_w_tray([14.0, 15.0, 16.0]);
        x.set_v_tray([17.0, 18.0, 19.0]);
        assert!(x.iter().enumerate().all(|(i, v)| *v == (i + 1) as f64), "{x:?}");
        assert_eq!((x.p_tray(), x.w_tray(), x.q_tray_wxyz()[0]), ([8.0, 9.0, 10.0], [14.0, 15.0, 16.0], 4.0));
    }
}
