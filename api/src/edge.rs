//! The bottom of the runtime: type-erased message operations, the in-process queues between a
//! producer port and an input port, the input and output slots an operator reads and writes,
//! and the lock-free wake-up of a unit thread. Depends on the messages crate only.

use std::any::Any;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, TryLockError};
use std::time::{Duration, Instant};

use palmflow_messages::{CodecError, Message, WireMeta};

/// Metadata of the value held by an input slot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SampleMeta {
    /// Publication counter of the stream.
    pub seq: u64,
    /// Time at which it became visible (publication time + modelled latency), ns.
    pub stamp_ns: u64,
}

#[doc(hidden)]
pub struct InSlot {
    #[doc(hidden)]
    pub value: Box<dyn Any + Send>,
    #[doc(hidden)]
    pub meta: SampleMeta,
    #[doc(hidden)]
    pub has: bool,
    #[doc(hidden)]
    pub fresh: bool,
}

#[doc(hidden)]
pub struct OutSlot {
    #[doc(hidden)]
    pub value: Box<dyn Any + Send>,
    #[doc(hidden)]
    pub dirty: bool,
}

/// Type-erased operations on one message type, built at compile time for every port.
#[derive(Clone, Copy)]
#[doc(hidden)]
pub struct Erased {
    #[doc(hidden)]
    pub new_value: fn() -> Box<dyn Any + Send>,
    #[doc(hidden)]
    pub new_edge: fn(usize) -> Arc<dyn Edge>,
    #[doc(hidden)]
    pub encode: fn(&dyn Any, WireMeta, &mut Vec<u8>) -> Result<(), CodecError>,
    #[doc(hidden)]
    pub decode: fn(&[u8], &mut (dyn Any + Send)) -> Result<WireMeta, CodecError>,
    #[doc(hidden)]
    pub to_json: fn(&dyn Any) -> serde_json::Value,
    /// [`Message::set_seq`].
    pub set_seq: fn(&mut (dyn Any + Send), u64),
}

impl Erased {
    #[doc(hidden)]
    pub const fn of<M: Message>() -> Erased {
        Erased {
            new_value: new_value::<M>,
            new_edge: new_edge::<M>,
            encode: encode_erased::<M>,
            decode: decode_erased::<M>,
            to_json: to_json::<M>,
            set_seq: set_seq::<M>,
        }
    }
}

fn new_value<M: Message>() -> Box<dyn Any + Send> {
    Box::new(M::default())
}
fn new_edge<M: Message>(cap: usize) -> Arc<dyn Edge> {
    Arc::new(TypedEdge::<M>::new(cap))
}
fn encode_erased<M: Message>(v: &dyn Any, meta: WireMeta, out: &mut Vec<u8>) -> Result<(), CodecError> {
    palmflow_messages::encode(v.downcast_ref::<M>().expect("erased type"), meta, out)
}
fn decode_erased<M: Message>(bytes: &[u8], dst: &mut (dyn Any + Send)) -> Result<WireMeta, CodecError> {
    let (meta, msg) = palmflow_messages::decode::<M>(bytes)?;
    *dst.downcast_mut::<M>().expect("erased type") = msg;
    Ok(meta)
}
fn set_seq<M: Message>(v: &mut (dyn Any + Send), seq: u64) {
    v.downcast_mut::<M>().expect("erased type").set_seq(seq);
}
fn to_json<M: Message>(v: &dyn Any) -> serde_json::Value {
    serde_json::to_value(v.downcast_ref::<M>().expect("erased type")).unwrap_or(serde_json::Value::Null)
}

/// Wakes one unit thread. Lock-free on the notifying side (a counter and an unpark), so a
/// 1 kHz loop never waits on a consumer that was preempted while it held a lock.
#[derive(Default)]
#[doc(hidden)]
pub struct Signal {
    count: AtomicU64,
    waiter: OnceLock<std::thread::Thread>,
}

impl Signal {
    #[doc(hidden)]
    pub fn notify(&self) {
        self.count.fetch_add(1, Ordering::AcqRel);
        if let Some(t) = self.waiter.get() {
            t.unpark();
        }
    }
    /// Makes the calling thread the one `notify` wakes (a unit's own thread, once).
    #[doc(hidden)]
    pub fn register_waiter(&self) {
        let _ = self.waiter.get_or_init(std::thread::current);
    }
    /// Waits until notified after `seen` (or `timeout`), then updates `seen`. Only the thread
    /// that registered (or, by default, the first to wait) is woken by `notify`.
    #[doc(hidden)]
    pub fn wait(&self, seen: &mut u64, timeout: Duration) {
        let me = self.waiter.get_or_init(std::thread::current);
        let deadline = Instant::now() + timeout;
        loop {
            let c = self.count.load(Ordering::Acquire);
            if c != *seen {
                *seen = c;
                return;
            }
            let now = Instant::now();
            if now >= deadline || me.id() != std::thread::current().id() {
                return;
            }
            std::thread::park_timeout(deadline - now);
        }
    }
}

/// A one-consumer queue between a producer port and an input port.
#[doc(hidden)]
pub trait Edge: Send + Sync {
    /// Appends a copy of `value` (drops the oldest sample beyond the capacity).
    fn push(&self, value: &dyn Any, meta: SampleMeta);
    /// As `push` if the queue's lock is free within a few microseconds; false (nothing pushed)
    /// if the consumer holds it longer (it may have been preempted while holding it).
    fn try_push(&self, value: &dyn Any, meta: SampleMeta) -> bool;
    /// Moves samples visible at `t_vis` into `slot` (the latest one, or the next one for queued
    /// inputs). True if `slot` changed.
    fn pull(&self, t_vis: u64, queued: bool, slot: &mut InSlot) -> bool;
    /// As `pull` if the queue's lock is free within a few microseconds; None (nothing moved, the
    /// samples stay for the next read) if the producer holds it longer: a realtime loop does not
    /// wait on a thread of lower priority that was preempted while holding it.
    fn try_pull(&self, t_vis: u64, queued: bool, slot: &mut InSlot) -> Option<bool>;
    /// Visible time of the oldest pending sample.
    fn earliest(&self) -> Option<u64>;
    /// Samples dropped because the queue was full.
    fn overflowed(&self) -> u64;
}

#[doc(hidden)]
pub struct EdgeQ<M> {
    #[doc(hidden)]
    pub items: VecDeque<(M, SampleMeta)>,
    free: Vec<M>,
    overflow: u64,
}

#[doc(hidden)]
pub struct TypedEdge<M> {
    #[doc(hidden)]
    pub q: Mutex<EdgeQ<M>>,
    cap: usize,
}

impl<M: Message> TypedEdge<M> {
    #[doc(hidden)]
    pub fn new(cap: usize) -> Self {
        let init = cap.clamp(4, 4096);
        TypedEdge {
            q: Mutex::new(EdgeQ {
                items: VecDeque::with_capacity(init),
                free: Vec::with_capacity(init + 1),
                overflow: 0,
            }),
            cap,
        }
    }
}

impl<M: Message> TypedEdge<M> {
    fn push_locked(&self, q: &mut EdgeQ<M>, value: &dyn Any, meta: SampleMeta) {
        let value = value.downcast_ref::<M>().expect("edge type checked at graph load");
        if q.items.len() >= self.cap {
            if let Some((old, _)) = q.items.pop_front() {
                q.free.push(old);
            }
            q.overflow += 1;
        }
        let mut slot = q.free.pop().unwrap_or_default();
        slot.clone_from(value);
        q.items.push_back((slot, meta));
    }
}

/// Attempts of `try_lock` (with a spin hint between them) before a non-blocking push gives up.
const TRY_PUSH_SPINS: u32 = 200;

impl<M: Message> Edge for TypedEdge<M> {
    fn push(&self, value: &dyn Any, meta: SampleMeta) {
        let mut q = self.q.lock().unwrap_or_else(|e| e.into_inner());
        self.push_locked(&mut q, value, meta);
    }

    fn try_push(&self, value: &dyn Any, meta: SampleMeta) -> bool {
        for _ in 0..TRY_PUSH_SPINS {
            match self.q.try_lock() {
                Ok(mut q) => {
                    self.push_locked(&mut q, value, meta);
                    return true;
                }
                Err(TryLockError::Poisoned(e)) => {
                    self.push_locked(&mut e.into_inner(), value, meta);
                    return true;
                }
                Err(TryLockError::WouldBlock) => std::hint::spin_loop(),
            }
        }
        false
    }

    fn pull(&self, t_vis: u64, queued: bool, slot: &mut InSlot) -> bool {
        let mut q = self.q.lock().unwrap_or_else(|e| e.into_inner());
        Self::pull_locked(&mut q, t_vis, queued, slot)
    }

    fn try_pull(&self, t_vis: u64, queued: bool, slot: &mut InSlot) -> Option<bool> {
        for _ in 0..TRY_PUSH_SPINS {
            match self.q.try_lock() {
                Ok(mut q) => return Some(Self::pull_locked(&mut q, t_vis, queued, slot)),
                Err(TryLockError::Poisoned(e)) => {
                    return Some(Self::pull_locked(&mut e.into_inner(), t_vis, queued, slot));
                }
                Err(TryLockError::WouldBlock) => std::hint::spin_loop(),
            }
        }
        None
    }

    fn earliest(&self) -> Option<u64> {
        self.q.lock().unwrap_or_else(|e| e.into_inner()).items.front().map(|(_, m)| m.stamp_ns)
    }

    fn overflowed(&self) -> u64 {
        self.q.lock().unwrap_or_else(|e| e.into_inner()).overflow
    }
}

impl<M: Message> TypedEdge<M> {
    fn pull_locked(q: &mut EdgeQ<M>, t_vis: u64, queued: bool, slot: &mut InSlot) -> bool {
        let mut changed = false;
        while q.items.front().is_some_and(|(_, m)| m.stamp_ns <= t_vis) {
            let Some((mut v, meta)) = q.items.pop_front() else { break };
            let dst = slot.value.downcast_mut::<M>().expect("slot type checked at graph load");
            std::mem::swap(dst, &mut v);
            q.free.push(v);
            slot.meta = meta;
            changed = true;
            if queued {
                break;
            }
        }
        changed
    }
}
