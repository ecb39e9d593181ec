//! A rogue Zenoh peer: a session of the test process (no palmflow process, no operator token)
//! that publishes on the graph's keys.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use palmflow_messages::{C3Plan, LCS_STATE_DIM, LcsState, WireMeta, decode, encode};
use zenoh::Wait;

pub struct Rogue {
    pub session: zenoh::Session,
    /// The newest robot state it heard (`state/lcs_state`).
    pub state: Arc<Mutex<Option<LcsState>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

/// Wall time, UNIX ns (the graph time of a realtime graph).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
}

impl Rogue {
    /// Connects to `endpoint` and listens to the robot's state.
    pub fn connect(endpoint: &str, graph: &str) -> Rogue {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"peer\"").unwrap();
        c.insert_json5("scouting/multicast/enabled", "false").unwrap();
        c.insert_json5("listen/endpoints", "[]").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]")).unwrap();
        let session = zenoh::open(c).wait().unwrap();
        let state = Arc::new(Mutex::new(None));
        let s2 = state.clone();
        let sub = session
            .declare_subscriber(format!("{graph}/state/lcs_state"))
            .callback(move |s| {
                if let Ok((_, m)) = decode::<LcsState>(&s.payload().to_bytes()) {
                    *s2.lock().unwrap() = Some(m);
                }
            })
            .wait()
            .unwrap();
        Rogue { session, state, _sub: sub }
    }

    /// Waits for the robot's state (the robot is running), at most `timeout`.
    pub fn wait_state(&self, timeout: Duration) -> Option<[f64; LCS_STATE_DIM]> {
        let t = std::time::Instant::now();
        while t.elapsed() < timeout {
            if let Some(s) = &*self.state.lock().unwrap() {
                return Some(s.x);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    /// Puts `bytes` on `key`, with `attachment` if given.
    pub fn put(&self, key: &str, bytes: Vec<u8>, attachment: Option<[u8; 8]>) {
        let mut p = self.session.put(key, bytes);
        if let Some(a) = attachment {
            p = p.attachment(a.to_vec());
        }
        p.wait().unwrap();
    }
}

/// A plan of `knots` knots that holds state `x` with zero force, knot 0 at `t0_ns`.
pub fn plan(x: [f64; LCS_STATE_DIM], t0_ns: u64, seq: u64) -> C3Plan {
    let knots = 5;
    C3Plan {
        stamp_ns: t0_ns,
        seq,
        t0_ns,
        dt_s: 0.075,
        n_knots: knots as u32,
        x: vec![x; knots],
        u: vec![[0.0; 3]; knots],
        lambda: Vec::new(),
        n_lambda: 0,
        solve_time_s: 0.001,
        iterations: 2,
        status: palmflow_messages::SolveStatus::Solved,
    }
}

/// The wire bytes of `plan` (seq and stamp in the header as the runtime would put them).
pub fn wire(plan: &C3Plan) -> Vec<u8> {
    let mut out = Vec::new();
    encode(plan, WireMeta { seq: plan.seq, stamp_ns: plan.stamp_ns }, &mut out).unwrap();
    out
}
