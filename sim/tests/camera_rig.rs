//! The camera rig renders the same frames on its own thread (realtime) as inline (lockstep),
//! delivers each its latency after the capture in both (a pipelined delay: every frame comes),
//! and drops a frame captured while the previous one is still being rendered.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use palmflow_sim::camera::{CameraParams, CameraRig};

fn poses(k: u64) -> (Isometry3<f64>, Isometry3<f64>) {
    let x = 0.7 - 0.0002 * k as f64;
    let tray = Isometry3::from_parts(Translation3::new(x, 0.0, 0.485), UnitQuaternion::identity());
    let ee = Isometry3::from_parts(Translation3::new(x - 0.15, 0.0, 0.47), UnitQuaternion::identity());
    (tray, ee)
}

#[test]
fn threaded_frames_equal_the_inline_ones_and_come_within_a_frame_period() {
    let params = CameraParams { rate_hz: 30.0, latency_s: 0.0, ..Default::default() };
    let mut inline = CameraRig::new(&params, false).unwrap();
    let mut threaded = CameraRig::new(&params, true).unwrap();
    let mut expected = Vec::new();
    let mut got = Vec::new();
    // 1 kHz ticks paced at about 1 ms of wall time each, for 0.5 s.
    for k in 0..500u64 {
        let t = k * 1_000_000;
        let (tray, ee) = poses(k);
        if let Some(f) = inline.tick(t, &tray, &ee).unwrap() {
            expected.push((f.index, f.capture_ns, f.image.data.clone()));
        }
        if let Some(f) = threaded.tick(t, &tray, &ee).unwrap() {
            got.push((f.index, f.capture_ns, f.image.data.clone(), t));
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    assert_eq!(threaded.dropped(), 0, "a 30 Hz camera has 33 ms to render each frame");
    assert!(expected.len() >= 15, "{} inline frames", expected.len());
    // Every frame captured early enough arrives, identical, before the next capture.
    let delivered: Vec<_> = got.iter().map(|g| g.0).collect();
    for (index, capture_ns, data) in expected.iter().filter(|e| e.1 < 450_000_000) {
        let g = got
            .iter()
            .find(|g| g.0 == *index)
            .unwrap_or_else(|| panic!("frame {index} never delivered: {delivered:?}"));
        assert_eq!(g.1, *capture_ns, "frame {index}: stamped with its capture time");
        assert!(g.2 == *data, "frame {index}: the threaded image differs from the inline one");
        assert!(
            g.3 - capture_ns < 34_000_000,
            "frame {index} delivered {} ms after capture",
            (g.3 - capture_ns) / 1_000_000
        );
    }
}

#[test]
fn a_frame_captured_while_the_previous_renders_is_dropped_and_counted() {
    // 1 kHz camera, ticks with no wall time between them: the renderer cannot keep up.
    let params = CameraParams { rate_hz: 1000.0, ..Default::default() };
    let mut rig = CameraRig::new(&params, true).unwrap();
    let mut delivered = 0;
    for k in 0..50u64 {
        let (tray, ee) = poses(k);
        delivered += rig.tick(k * 1_000_000, &tray, &ee).unwrap().is_some() as u64;
    }
    assert!(rig.dropped() > 0, "no frame dropped");
    assert!(
        delivered + rig.dropped() <= 50 && delivered + rig.dropped() >= 48,
        "{delivered} delivered, {} dropped",
        rig.dropped()
    );
}

#[test]
fn every_frame_is_delivered_its_latency_after_capture_in_both_clocks() {
    // 30 Hz with a 50 ms delivery delay: more than a frame period, so two frames are on their
    // way at times; none may be lost to the delay.
    let params = CameraParams { rate_hz: 30.0, latency_s: 0.05, ..Default::default() };
    for threaded in [false, true] {
        let mut rig = CameraRig::new(&params, threaded).unwrap();
        let mut got = Vec::new();
        for k in 0..600u64 {
            let t = k * 1_000_000;
            let (tray, ee) = poses(k);
            if let Some(f) = rig.tick(t, &tray, &ee).unwrap() {
                got.push((f.index, f.capture_ns, t));
            }
            if threaded {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        // Frames 0..=16 are captured at 0, 34, ..., 534 ms (the first 1 ms tick at or after
        // k / 30 s) and due by 584 ms.
        let indices: Vec<u64> = got.iter().map(|g| g.0).collect();
        assert_eq!(rig.dropped(), 0, "threaded {threaded}");
        assert_eq!(&indices[..17], &(0..17).collect::<Vec<_>>()[..], "threaded {threaded}: every frame, in order");
        for (index, capture_ns, delivered_ns) in &got {
            let late_ms = (delivered_ns - capture_ns) as f64 * 1e-6;
            assert!(late_ms >= 50.0, "threaded {threaded}: frame {index} delivered {late_ms} ms after capture");
            if !threaded {
                assert_eq!(late_ms, 50.0, "lockstep: frame {index} exactly its latency late");
            }
        }
    }
}
