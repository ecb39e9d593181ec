//! The simulator's camera: when frames are captured, where they are rendered, and when they are
//! delivered.
//!
//! A frame captured at `t` is delivered (published) at `t + latency_s` at the earliest, in either
//! clock: a real camera's exposure, readout and transfer take that long, and the frames keep
//! coming at the frame rate meanwhile (a pipelined delay, no frame is lost to it).
//!
//! In a lockstep graph a frame is rendered inside the simulator's tick, so the run stays
//! deterministic whatever the machine's speed. In a realtime graph the simulator stands where the
//! robot would and must step at 1 kHz of wall time, so the image (a few ms of work) is rendered on
//! a thread of its own: the tick only hands over the poses at the capture time and later picks
//! the finished image up (delivered then, or at its delivery time if that is later). A frame
//! captured while the previous one is still being rendered is dropped and counted, as a real
//! camera drops frames it cannot deliver.

use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};

use nalgebra::Isometry3;

use super::{Camera, CameraError, CameraParams, CapturedFrame, FrameClock, MonoImage, SceneParams, render_scene};

/// A delivered frame: its index, capture time (the image's stamp) and pixels.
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
    Inline(Box<Camera>),
    /// Rendered on a worker thread (realtime), one frame at a time.
    Worker { jobs: SyncSender<Job>, done: Receiver<Done>, in_flight: bool },
}

/// The camera of the simulator: frame clock, renderer and the frames on their way.
///
/// Every image buffer is made at construction: those on their way (being rendered or waiting
/// for their delivery time, at most [`FrameClock::max_in_transit`]), the one shown for a tick,
/// and one spare.
pub struct CameraRig {
    clock: FrameClock,
    renderer: Renderer,
    /// Free image buffers.
    pool: Vec<MonoImage>,
    /// Rendered frames waiting for their delivery time, oldest first.
    pending: VecDeque<(CapturedFrame, MonoImage)>,
    /// The frame delivered at the last tick.
    shown: Option<(CapturedFrame, MonoImage)>,
    dropped: u64,
}

fn thread_error(value: String) -> CameraError {
    CameraError::InvalidParameter { field: "camera", rule: "needs its render thread", value }
}

impl CameraRig {
    /// A camera that renders in the caller's thread (`threaded` false) or on its own thread.
    pub fn new(params: &CameraParams, threaded: bool) -> Result<CameraRig, CameraError> {
        let mut camera = Camera::new(params.clone(), SceneParams::default())?;
        let clock = FrameClock::new(params.rate_hz, params.latency_s);
        let buffers = clock.max_in_transit() + 2;
        let pool: Vec<MonoImage> = (0..buffers).map(|_| camera.new_image()).collect();
        let renderer = if threaded {
            let (jobs, rx) = sync_channel::<Job>(1);
            let (tx, done) = sync_channel::<Done>(1);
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
            Renderer::Worker { jobs, done, in_flight: false }
        } else {
            Renderer::Inline(Box::new(camera))
        };
        Ok(CameraRig { clock, renderer, pool, pending: VecDeque::with_capacity(buffers), shown: None, dropped: 0 })
    }

    /// Frames captured but never delivered (the renderer was still busy with the previous one).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Call once per simulation tick at graph time `now_ns` with the poses of that instant:
    /// captures a frame when one is due, and returns the frame whose delivery time has come
    /// (rendered, and at least the latency after its capture), valid until the next call.
    pub fn tick(
        &mut self,
        now_ns: u64,
        x_w_tray: &Isometry3<f64>,
        x_w_ee: &Isometry3<f64>,
    ) -> Result<Option<Frame<'_>>, CameraError> {
        if let Some((_, image)) = self.shown.take() {
            self.pool.push(image);
        }
        if let Renderer::Worker { done, in_flight, .. } = &mut self.renderer {
            match done.try_recv() {
                Ok((frame, Ok(image))) => {
                    *in_flight = false;
                    self.pending.push_back((frame, image));
                }
                Ok((_, Err((e, image)))) => {
                    *in_flight = false;
                    self.pool.push(image);
                    return Err(e);
                }
                Err(TryRecvError::Empty) => {}
                Err(TryRecvError::Disconnected) => return Err(thread_error("it ended (panicked)".into())),
            }
        }
        if let Some(frame) = self.clock.poll(now_ns) {
            self.capture(frame, x_w_tray, x_w_ee)?;
        }
        if self.pending.front().is_some_and(|(f, _)| f.deliver_ns <= now_ns) {
            self.shown = self.pending.pop_front();
        }
        Ok(self.shown.as_ref().map(|(f, image)| Frame { index: f.index, capture_ns: f.capture_ns, image }))
    }

    /// Renders `frame` (inline) or hands it to the render thread, or drops it.
    fn capture(
        &mut self,
        frame: CapturedFrame,
        x_w_tray: &Isometry3<f64>,
        x_w_ee: &Isometry3<f64>,
    ) -> Result<(), CameraError> {
        let busy = matches!(self.renderer, Renderer::Worker { in_flight: true, .. });
        let Some(mut image) = (!busy).then(|| self.pool.pop()).flatten() else {
            self.dropped += 1;
            return Ok(());
        };
        match &mut self.renderer {
            Renderer::Inline(camera) => {
                if let Err(e) = render_scene(camera, x_w_tray, x_w_ee, frame.index, &mut image) {
                    self.pool.push(image);
                    return Err(e);
                }
                self.pending.push_back((frame, image));
            }
            Renderer::Worker { jobs, in_flight, .. } => {
                match jobs.try_send(Job { frame, x_w_tray: *x_w_tray, x_w_ee: *x_w_ee, image }) {
                    Ok(()) => *in_flight = true,
                    Err(TrySendError::Full(job) | TrySendError::Disconnected(job)) => {
                        self.pool.push(job.image);
                        self.dropped += 1;
                    }
                }
            }
        }
        Ok(())
    }
}
