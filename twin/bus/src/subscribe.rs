//! Typed subscribers: a FIFO queue for lockstep, and the latest value for the world.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use twin_protocol::{encoding, DecodeError, Message, Prefix, Topic};
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::{declare_error, decode_expected, lock, on_message, BusError};

/// What a typed subscriber received.
#[derive(Debug)]
pub enum Received<M> {
    Message(M),
    /// A sample that is not a valid `M` (counted in [`Sub::invalid`]).
    Invalid(DecodeError),
    Timeout,
}

/// A typed subscriber with a FIFO queue (nothing is dropped: lockstep needs every message).
pub struct Sub<M> {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    expected: Encoding,
    invalid: u64,
    _m: PhantomData<fn() -> M>,
}

impl<M: Message> Sub<M> {
    pub fn new(session: &Session, prefix: &Prefix, topic: &Topic<M>) -> Result<Self, BusError> {
        let key = prefix.key(topic);
        let subscriber = session
            .declare_subscriber(key.clone())
            .with(zenoh::handlers::FifoChannel::new(16_384))
            .wait()
            .map_err(declare_error("subscriber", &key))?;
        Ok(Sub {
            subscriber,
            expected: Encoding::from(encoding::<M>()),
            invalid: 0,
            _m: PhantomData,
        })
    }

    fn take(&mut self, s: Option<Sample>) -> Received<M> {
        match s {
            None => Received::Timeout,
            Some(s) => match decode_expected::<M>(&s, &self.expected) {
                Ok(m) => Received::Message(m),
                Err(e) => {
                    self.invalid += 1;
                    Received::Invalid(e)
                }
            },
        }
    }

    /// Waits up to `timeout` for the next sample.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Received<M> {
        let s = self.subscriber.recv_timeout(timeout).ok().flatten();
        self.take(s)
    }

    /// The next queued sample, without waiting.
    pub fn try_recv(&mut self) -> Received<M> {
        let s = self.subscriber.try_recv().ok().flatten();
        self.take(s)
    }

    /// Samples that did not decode.
    pub fn invalid(&self) -> u64 {
        self.invalid
    }
}

/// The newest message of a topic and when it arrived, shared with the callback.
type Slot<M> = Arc<Mutex<Option<(M, Instant)>>>;

/// The newest valid message of a topic with its arrival time, kept by a callback (it runs on
/// zenoh's thread, or on the publisher's thread in a shared session, so it only moves the
/// decoded message into its slot: no allocation per sample).
pub struct Latest<M> {
    slot: Slot<M>,
    invalid: Arc<AtomicU64>,
    last_error: Arc<Mutex<Option<DecodeError>>>,
    _subscriber: Subscriber<()>,
}

impl<M: Message + Clone + Send + Sync + 'static> Latest<M> {
    pub fn new(session: &Session, prefix: &Prefix, topic: &Topic<M>) -> Result<Self, BusError> {
        Self::with_hook(session, prefix, topic, |_, _| {})
    }

    /// Like [`Latest::new`], and `hook` sees every valid message as it arrives.
    pub fn with_hook(
        session: &Session,
        prefix: &Prefix,
        topic: &Topic<M>,
        hook: impl Fn(&M, Instant) + Send + Sync + 'static,
    ) -> Result<Self, BusError> {
        let slot: Slot<M> = Arc::new(Mutex::new(None));
        let invalid = Arc::new(AtomicU64::new(0));
        let last_error = Arc::new(Mutex::new(None));
        let (s2, i2, e2) = (slot.clone(), invalid.clone(), last_error.clone());
        let subscriber = on_message(session, prefix, topic, move |m, now| match m {
            Ok(m) => {
                hook(&m, now);
                *lock(&s2) = Some((m, now));
            }
            Err(e) => {
                i2.fetch_add(1, Ordering::Relaxed);
                *lock(&e2) = Some(e);
            }
        })?;
        Ok(Latest {
            slot,
            invalid,
            last_error,
            _subscriber: subscriber,
        })
    }

    /// A copy of the newest message and when it arrived.
    pub fn get(&self) -> Option<(M, Instant)> {
        lock(&self.slot).clone()
    }

    /// `f` of the newest message and its arrival time, without copying it.
    pub fn with<R>(&self, f: impl FnOnce(Option<&(M, Instant)>) -> R) -> R {
        f(lock(&self.slot).as_ref())
    }

    /// Samples that did not decode, and the last such error.
    pub fn invalid(&self) -> (u64, Option<DecodeError>) {
        (
            self.invalid.load(Ordering::Relaxed),
            lock(&self.last_error).clone(),
        )
    }
}
