//! The simulator's camera: when frames are captured and where they are rendered.
//!
//! In a lockstep graph a frame is rendered inside the simulator's tick, so the run stays
//! deterministic whatever the machine's speed. In a realtime graph the simulator stands where the
//! robot would and must step at 1 kHz of wall time, so the image (a few ms of work) is rendered on
//! a thread of its own: the tick only hands over the poses at the capture time and later picks
//! the finished image up. A frame captured while the previous one is still being rendered is
//! dropped and counted, as a real camera drops frames it cannot deliver.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};

use nalgebra::Isometry3;

use super::{Camera, CameraError, CameraParams, CapturedFrame, FrameClock, MonoImage, SceneParams, render_scene};

/// A finished frame: its index, capture time (the image's stamp) and pixels.
pub struct Frame<'a> {
    /// 0, 1, 2, ... (seeds the pixel noise).
    pub index: u64,
    /// Capture time, graph ns.
    pub capture_ns: u64,
    /// The image.
    pub image: &'a MonoImage,
}

struct Job {
    frame: CapturedFrame,
    x_w_tray: Isometry3<f64>,
    x_w_ee: Isometry3<f64>,
    image: MonoImage,
}

type Done = (CapturedFrame, Result<MonoImage, (CameraError, MonoImage)>);

enum Renderer {
    /// Rendered in the caller's thread (lockstep).
    Inline { camera: Box<Camera>, image: MonoImage },
    /// Rendered on a worker thread (realtime), into one of two buffers: one at the worker or in
    /// `pool`, the other in `pool` or shown for one tick in `ready`.
    Worker {
        jobs: SyncSender<Job>,
        done: Receiver<Done>,
        pool: Vec<MonoImage>,
        in_flight: bool,
        ready: Option<(CapturedFrame, MonoImage)>,
    },
}

/// The camera of the simulator: frame clock and renderer.
pub struct CameraRig {
    clock: FrameClock,
    renderer: Renderer,
    dropped: u64,
}

fn thread_error(value: String) -> CameraError {
    CameraError::InvalidParameter { field: "camera", rule: "needs its render thread", value }
}

impl CameraRig {
    /// A camera that renders in the caller's thread (`threaded` false) or on its own thread.
    pub fn new(params: &CameraParams, threaded: bool) -> Result<CameraRig, CameraError> {
        let mut camera = Camera::new(params.clone(), SceneParams::default())?;
        let clock = FrameClock::new(params);
        let image = camera.new_image();
        let renderer = if threaded {
            let (jobs, rx) = sync_channel::<Job>(1);
            let (tx, done) = sync_channel::<Done>(1);
            let pool = vec![image, camera.new_image()];
            std::thread::Builder::new()
                .name("sim-camera".into())
                .spawn(move || {
                    // Ends when the rig (the sending side) is dropped.
                    while let Ok(mut job) = rx.recv() {
                        let r = render_scene(&mut camera, &job.x_w_tray, &job.x_w_ee, job.frame.index, &mut job.image);
                        let out = match r {
                            Ok(()) => Ok(job.image),
                            Err(e) => Err((e, job.image)),
                        };
                        if tx.send((job.frame, out)).is_err() {
                            break;
                        }
                    }
                })
                .map_err(|e| thread_error(e.to_string()))?;
            Renderer::Worker { jobs, done, pool, in_flight: false, ready: None }
        } else {
            Renderer::Inline { camera: Box::new(camera), image }
        };
        Ok(CameraRig { clock, renderer, dropped: 0 })
    }

    /// Frames captured but never delivered (the renderer was still busy with the previous one).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Call once per simulation tick at graph time `now_ns` with the poses of that instant:
    /// captures a frame when one is due, and returns the frame finished since the last call
    /// (inline: the one captured now), valid until the next call.
    pub fn tick(
        &mut self,
        now_ns: u64,
        x_w_tray: &Isometry3<f64>,
        x_w_ee: &Isometry3<f64>,
    ) -> Result<Option<Frame<'_>>, CameraError> {
        let due = self.clock.poll(now_ns);
        match &mut self.renderer {
            Renderer::Inline { camera, image } => {
                let Some(f) = due else { return Ok(None) };
                render_scene(camera, x_w_tray, x_w_ee, f.index, image)?;
                Ok(Some(Frame { index: f.index, capture_ns: f.capture_ns, image }))
            }
            Renderer::Worker { jobs, done, pool, in_flight, ready } => {
                if let Some((_, image)) = ready.take() {
                    pool.push(image);
                }
                match done.try_recv() {
                    Ok((frame, Ok(image))) => {
                        *in_flight = false;
                        *ready = Some((frame, image));
                    }
                    Ok((_, Err((e, image)))) => {
                        *in_flight = false;
                        pool.push(image);
                        return Err(e);
                    }
                    Err(TryRecvError::Empty) => {}
                    Err(TryRecvError::Disconnected) => return Err(thread_error("it ended (panicked)".into())),
                }
                if let Some(frame) = due {
                    match pool.pop() {
                        Some(image) if !*in_flight => {
                            let job = Job { frame, x_w_tray: *x_w_tray, x_w_ee: *x_w_ee, image };
                            match jobs.try_send(job) {
                                Ok(()) => *in_flight = true,
                                Err(TrySendError::Full(job) | TrySendError::Disconnected(job)) => {
                                    pool.push(job.image);
                                    self.dropped += 1;
                                }
                            }
                        }
                        image => {
                            pool.extend(image);
                            self.dropped += 1;
                        }
                    }
                }
                Ok(ready.as_ref().map(|(f, image)| Frame { index: f.index, capture_ns: f.capture_ns, image }))
            }
        }
    }
}
