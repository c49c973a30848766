//! A live view of a C control loop (feature `live`, off by default): [`wa_live_start`] serves the controller's
//! ticks over the Foxglove WebSocket protocol, with the channels and schemas of a run's log, until
//! [`wa_live_stop`] or `wa_controller_free`.
//!
//! The tick only copies a fixed-size record into a bounded queue (a full queue drops the record and counts it:
//! the loop never waits on the view); the log's writer thread encodes it and the server sends it
//! ([`wholearm_log::live`]). Behind a feature because the server brings an async runtime (tokio) into the library.

use std::ffi::{CStr, c_char};
use std::net::SocketAddr;

use nalgebra::Isometry3;
use wholearm_log::{LiveSetup, LogSetup, Recorder, TickRecord, record::MAX_OBJECTS};

use crate::{WA_ERR_INVALID, WA_ERR_IO, WA_ERR_NULL, WA_OK, WaController, guard};

/// The live view attached to a controller handle.
pub(crate) struct Live {
    recorder: Recorder,
    /// Sum of the ticks' `dt` since the view started, s: the records' time.
    t: f64,
}

impl Live {
    /// Queues the tick `c` just ran (no allocation, never waits).
    pub(crate) fn record(&mut self, c: &WaController, dt: f64) {
        if dt.is_finite() && dt > 0.0 {
            self.t += dt;
        }
        let base = Isometry3::identity();
        let mut r = TickRecord::of_controller(self.t, "live", c.controller.state(), &c.output, &c.command, &base);
        // Obstacles the caller moves (wa_set_obstacle_pose) are drawn where they are now.
        let entries = c.obstacles.entries();
        r.moving_len = entries.len().min(MAX_OBJECTS);
        for (slot, e) in r.moving.iter_mut().zip(entries) {
            *slot = e.obstacle().pose;
        }
        self.recorder.record(&r);
    }
}

/// Serves `controller`'s loop live over the Foxglove WebSocket protocol at `addr` ("host:port", NUL-terminated;
/// NULL: 127.0.0.1:8765; port 0: any free port) until [`wa_live_stop`]: open `ws://host:port` in Foxglove or
/// Lichtblick. `dt` is the loop's period (s; it sets the 3-D frames' rate, about 50 Hz). `port` may be NULL, else
/// it receives the port served. From then on every `wa_tick` is shown (its time the sum of the ticks' `dt`), with
/// the robot at the origin and the obstacles set at this call (those the caller moves, up to 8, where they are at
/// each tick). A tick copies its record into a bounded queue of
/// a quarter of a second of ticks and never waits: a full queue drops the record and counts it. A viewer that
/// stalls loses its oldest messages and stays connected. A tick that queues its record allocates nothing but
/// shares a brief lock with the view's writer thread. Starting again replaces the view (on the same address the
/// old server may hold the port a moment longer: `WA_ERR_IO`, try again).
///
/// Returns `WA_OK`; `WA_ERR_NULL` (null handle), `WA_ERR_INVALID` (an address that is not "host:port" with an IP
/// host, or `dt` not finite and positive), `WA_ERR_IO` (the address cannot be served: taken, or not this
/// machine's), each with a text in `wa_last_error`. Allocates and starts threads: call it outside the real-time section.
///
/// # Safety
/// `controller` must be null or a live handle, `addr` null or a NUL-terminated string, `port` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_live_start(
    controller: *mut WaController,
    addr: *const c_char,
    dt: f64,
    port: *mut u16,
) -> i32 {
    guard(|| {
        let Some(c) = (unsafe { controller.as_mut() }) else { return WA_ERR_NULL };
        let text = if addr.is_null() {
            wholearm_log::live::DEFAULT_ADDR.to_string()
        } else {
            unsafe { CStr::from_ptr(addr) }.to_string_lossy().into_owned()
        };
        let Ok(addr) = text.parse::<SocketAddr>() else {
            c.set_error(format_args!(
                "live view address '{text}': not host:port with an IP host (e.g. 127.0.0.1:8765)"
            ));
            return WA_ERR_INVALID;
        };
        if !(dt.is_finite() && dt > 0.0) {
            c.set_error(format_args!("live view: dt = {dt}: the loop's period must be finite and positive, s"));
            return WA_ERR_INVALID;
        }
        // The old view first: the address may be the same.
        drop(c.live.take());
        drop(c.retired.take());
        let robot = c.controller.robot().clone();
        let setup = LogSetup {
            live: Some(LiveSetup::at(addr)),
            obstacles: c.obstacles.entries().iter().map(|e| e.obstacle().clone()).collect(),
            moving: (0..c.obstacles.len().min(MAX_OBJECTS)).collect(),
            ..LogSetup::new(robot, dt)
        };
        match Recorder::start(setup) {
            Ok(recorder) => {
                if let (Some(out), Some(served)) = (unsafe { port.as_mut() }, recorder.live_addr()) {
                    *out = served.port();
                }
                c.live = Some(Box::new(Live { recorder, t: 0.0 }));
                WA_OK
            }
            Err(e) => {
                c.set_error(format_args!("{e}"));
                WA_ERR_IO
            }
        }
    })
}

/// Waits until a viewer of `controller`'s live view has subscribed to the ticks, at most `seconds` (finite, ≥ 0):
/// 1 if one has, 0 if none did in time or there is no live view; `WA_ERR_NULL`, or `WA_ERR_INVALID` for `seconds`.
/// Blocks: call it before the real-time section (ticks before a viewer subscribes are not shown to it).
///
/// # Safety
/// `controller` must be null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_live_wait_viewer(controller: *mut WaController, seconds: f64) -> i32 {
    guard(|| {
        let Some(c) = (unsafe { controller.as_mut() }) else { return WA_ERR_NULL };
        let Ok(timeout) = std::time::Duration::try_from_secs_f64(seconds) else {
            c.set_error(format_args!("live view: wait {seconds} s: not a finite number of seconds ≥ 0"));
            return WA_ERR_INVALID;
        };
        c.live.as_ref().is_some_and(|l| l.recorder.wait_for_viewer(timeout)) as i32
    })
}

/// Stops `controller`'s live view (if it has one): the viewers get what is queued for them (for at most two
/// seconds), then are disconnected. `dropped` may be NULL, else it receives the ticks dropped at the full queue.
/// Returns `WA_OK` or `WA_ERR_NULL`. Call it outside the real-time section.
///
/// # Safety
/// `controller` must be null or a live handle, `dropped` null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_live_stop(controller: *mut WaController, dropped: *mut u64) -> i32 {
    guard(|| {
        let Some(c) = (unsafe { controller.as_mut() }) else { return WA_ERR_NULL };
        drop(c.retired.take());
        let lost = match c.live.take() {
            Some(live) => {
                let lost = live.recorder.dropped();
                let _ = live.recorder.finish(None);
                lost
            }
            None => 0,
        };
        if let Some(out) = unsafe { dropped.as_mut() } {
            *out = lost;
        }
        WA_OK
    })
}
