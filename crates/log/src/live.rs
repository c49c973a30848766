//! The live view: a run served over the Foxglove WebSocket protocol while it goes, with the log's channels and
//! schemas, so Foxglove (or Lichtblick) shows the arm, the scene and the plots before the run ends.
//!
//! Why it is built this way:
//! - **One context, two kinds of sink.** The writer thread logs every message once into a Foxglove [`Context`];
//!   the MCAP file and each connected viewer are sinks of it. So the live view has exactly the log's channels,
//!   schemas and log times, and there is one writer of each message (no second encoder to drift).
//! - **The run never waits on a viewer.** The control loop hands records to the [`Recorder`](crate::Recorder)'s
//!   bounded queue as it always did ([`Backpressure`](crate::Backpressure): a real-time loop drops and counts, an
//!   offline run waits for the *writer*, never for a socket). Foxglove's server gives each viewer a bounded backlog
//!   ([`LiveSetup::backlog`] messages) and, when it is full, drops that viewer's oldest message: a viewer that
//!   stalls loses old frames and stays connected; one that disconnects is forgotten; the file loses nothing.
//!   Foxglove does not count a viewer's drops (it has no statistics API), so a viewer sees them as gaps in the
//!   per-tick channels' log times; what the run drops is the recorder's count, in the file and in
//!   [`LogStats`](crate::LogStats).
//! - **Messages logged once are latched.** WebSocket channels do not keep their last message, so a viewer that
//!   subscribes after `/robot/limits` and `/scene/obstacles` were logged would never see the obstacles. The writer
//!   keeps those messages ([`Latch`]) and the server sends them again to each viewer, and to it alone, when it
//!   subscribes. They are kept before they are logged, so a viewer gets each at least once: twice if its
//!   subscription lands between the two (the server registers it before it calls back), which a viewer shows
//!   as the same scene; never not at all, as it could when they were logged first.
//! - **Behind the `live` feature**, off by default: the server runs on tokio, which a real-time library that links
//!   the log should not carry unless asked. Without the feature a [`LiveSetup`] is refused with a reason.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use foxglove::{Channel, Encode, PartialMetadata, SinkId};

/// The live view's default address: Foxglove's own default for a WebSocket connection.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Where and how a live view is served.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveSetup {
    /// The address to listen on; port 0 takes any free port ([`Recorder::live_addr`](crate::Recorder::live_addr)
    /// says which). An address other than a loopback one serves the run to the network.
    pub addr: SocketAddr,
    /// Messages queued for each viewer before its oldest are dropped (a run logs a few messages a tick and about
    /// ten more a 3-D frame).
    pub backlog: usize,
    /// How long, after the run's last message, the server stays up so that viewers get what is queued for them; it
    /// stops sooner once no viewer is connected.
    pub linger: Duration,
}

impl LiveSetup {
    /// A live view at `addr` with Foxglove's default backlog (1024 messages) and a linger of two seconds.
    pub fn at(addr: SocketAddr) -> LiveSetup {
        LiveSetup { addr, backlog: 1024, linger: Duration::from_secs(2) }
    }
}

/// A message to send again to a viewer when it subscribes to its channel.
type Resend = Box<dyn Fn(Option<SinkId>) + Send + Sync>;

/// The messages a log writes once (limits, static obstacles), kept to be sent again to each viewer that subscribes
/// later (see the module's docs). Without a live view nothing subscribes, and it only holds them.
#[derive(Default)]
pub(crate) struct Latch {
    kept: Mutex<Vec<(String, Resend)>>,
}

impl Latch {
    /// Keeps `msg`, logged on `channel` at `ns`, to resend.
    pub(crate) fn keep<T: Encode + Send + Sync + 'static>(&self, channel: &Arc<Channel<T>>, msg: T, ns: u64) {
        let (topic, channel) = (channel.topic().to_string(), Arc::clone(channel));
        let resend: Resend =
            Box::new(move |sink| channel.log_with_meta_to_sink(&msg, PartialMetadata::with_log_time(ns), sink));
        if let Ok(mut kept) = self.kept.lock() {
            kept.push((topic, resend));
        }
    }

    /// Sends the kept messages of `topic` to `sink` only.
    #[cfg_attr(not(feature = "live"), allow(dead_code))]
    pub(crate) fn resend(&self, topic: &str, sink: Option<SinkId>) {
        if let Ok(kept) = self.kept.lock() {
            kept.iter().filter(|(t, _)| t == topic).for_each(|(_, resend)| resend(sink));
        }
    }
}

#[cfg(feature = "live")]
pub(crate) use server::Server;

#[cfg(feature = "live")]
mod server {
    use std::net::SocketAddr;
    use std::sync::{Arc, Condvar, Mutex};
    use std::time::{Duration, Instant};

    use foxglove::websocket::{ChannelView, Client, ServerListener};
    use foxglove::{Context, WebSocketServerHandle};

    use super::{Latch, LiveSetup};
    use crate::LogError;
    use crate::messages::topic;

    /// How many viewers have subscribed to the per-tick state so far, with a condition to wait on.
    #[derive(Default)]
    struct Viewers {
        subscribed: Mutex<u64>,
        changed: Condvar,
    }

    /// The server's callbacks (on a tokio thread; they must not block): resend the latched messages, count the
    /// viewers.
    struct Listener {
        latch: Arc<Latch>,
        viewers: Arc<Viewers>,
    }

    impl ServerListener for Listener {
        fn on_subscribe(&self, client: Client, channel: ChannelView) {
            self.latch.resend(channel.topic(), client.sink_id());
            if channel.topic() == topic::STATE
                && let Ok(mut n) = self.viewers.subscribed.lock()
            {
                *n += 1;
                self.viewers.changed.notify_all();
            }
        }
    }

    /// A running live view.
    pub(crate) struct Server {
        handle: WebSocketServerHandle,
        addr: SocketAddr,
        viewers: Arc<Viewers>,
        linger: Duration,
    }

    impl Server {
        /// Starts serving `ctx`'s channels at `setup.addr`.
        pub(crate) fn start(ctx: &Arc<Context>, setup: &LiveSetup, latch: Arc<Latch>) -> Result<Server, LogError> {
            let fail = |message: String| LogError::Live { addr: setup.addr.to_string(), message };
            // The server binds "{host}:{port}": an IPv6 host goes in brackets.
            let host = match setup.addr {
                SocketAddr::V4(a) => a.ip().to_string(),
                SocketAddr::V6(a) => format!("[{}]", a.ip()),
            };
            let viewers = Arc::new(Viewers::default());
            let listener = Arc::new(Listener { latch, viewers: Arc::clone(&viewers) });
            let handle = ctx
                .websocket_server()
                .name("wholearm")
                .bind(host, setup.addr.port())
                .message_backlog_size(setup.backlog.max(1))
                .listener(listener)
                .start_blocking()
                .map_err(|e| fail(e.to_string()))?;
            let addr = SocketAddr::new(setup.addr.ip(), handle.port());
            Ok(Server { handle, addr, viewers, linger: setup.linger })
        }

        /// The address served (with the port taken, for port 0).
        pub(crate) fn addr(&self) -> SocketAddr {
            self.addr
        }

        /// Viewers connected now.
        pub(crate) fn connected(&self) -> usize {
            self.handle.client_count()
        }

        /// Waits until a viewer has subscribed to the per-tick state, at most `timeout`; whether one did.
        pub(crate) fn wait_for_viewer(&self, timeout: Duration) -> bool {
            let Ok(n) = self.viewers.subscribed.lock() else { return false };
            self.viewers.changed.wait_timeout_while(n, timeout, |n| *n == 0).is_ok_and(|(n, _)| *n > 0)
        }

        /// Stops serving: after the linger (or as soon as no viewer is connected), the viewers are disconnected.
        /// It never waits on a viewer: a stalled one is cut off, not drained.
        pub(crate) fn stop(self) {
            let start = Instant::now();
            while self.handle.client_count() > 0 && start.elapsed() < self.linger {
                std::thread::sleep(Duration::from_millis(10));
            }
            // Dropping the shutdown handle aborts the viewers' tasks instead of waiting for a goodbye that a
            // stalled viewer's full socket would never let through.
            drop(self.handle.stop());
        }
    }
}
