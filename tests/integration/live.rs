//! The live view (`run --live`, `Recorder` with a `LiveSetup`, `wa_live_start`): a WebSocket client written here
//! from the protocol (subprotocol `foxglove.sdk.v1`, JSON advertisements with base64 schemas, binary message
//! frames) connects, subscribes and decodes every message with the schema the server advertised. Counts show that
//! every tick reaches the file and either a viewer or the recorder's drop count, and that a viewer that stalls or
//! vanishes holds up nothing.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpStream};
use std::sync::mpsc;
use std::time::Duration;

use base64::prelude::*;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

use wholearm::log::messages::{state, topic};
use wholearm::log::{Backpressure, LiveSetup, LogError, LogSetup, Recorder, TickRecord};

/// A viewer: a WebSocket client of the live view that subscribes to every channel it is told of.
struct Viewer {
    ws: WebSocket<TcpStream>,
    /// Subscription id → (topic, the schema's message).
    subscriptions: HashMap<u32, (String, MessageDescriptor)>,
}

/// A message a viewer received: its topic, log time (ns) and the message decoded with the advertised schema.
struct Received {
    topic: String,
    log_time: u64,
    message: DynamicMessage,
}

impl Viewer {
    /// Connects to the live view at `port` (a read blocks at most 20 s: a server that hangs fails the test).
    fn connect(port: u16) -> Viewer {
        let tcp = TcpStream::connect(("127.0.0.1", port)).expect("connect to the live view");
        tcp.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        let mut request = format!("ws://127.0.0.1:{port}/").into_client_request().unwrap();
        request.headers_mut().insert("sec-websocket-protocol", HeaderValue::from_static("foxglove.sdk.v1"));
        let (ws, response) = tungstenite::client(request, tcp).expect("WebSocket handshake");
        assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.sdk.v1");
        Viewer { ws, subscriptions: HashMap::new() }
    }

    /// Reads until `topic` has been advertised (subscribing to everything advertised on the way).
    fn subscribe_until(&mut self, wanted: &str) {
        while !self.subscriptions.values().any(|(t, _)| t == wanted) {
            let frame = self.ws.read().expect("read from the live view");
            assert!(self.take(frame).is_none(), "a message before any subscription");
        }
    }

    /// Handles one frame: advertisements are subscribed to, message data decoded and returned.
    fn take(&mut self, frame: Message) -> Option<Received> {
        match frame {
            Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(text.as_str()).expect("JSON control message");
                if v["op"] == "advertise" {
                    self.subscribe(&v);
                }
                None
            }
            Message::Binary(b) => {
                assert_eq!(b[0], 0x01, "a message-data frame");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let (topic, desc) = self.subscriptions.get(&id).expect("a frame of a subscription of ours");
                let message = DynamicMessage::decode(desc.clone(), &b[13..])
                    .unwrap_or_else(|e| panic!("{topic}: does not decode with its advertised schema: {e}"));
                Some(Received { topic: topic.clone(), log_time, message })
            }
            _ => None,
        }
    }

    /// Subscribes to every channel of an advertisement, decoding each channel's schema. The per-tick state comes
    /// last: the server takes a subscription's channels in order, and the run (which waits for a viewer of the
    /// state) then starts with every channel subscribed.
    fn subscribe(&mut self, advertise: &serde_json::Value) {
        let mut list = Vec::new();
        for c in advertise["channels"].as_array().expect("channels") {
            assert_eq!((c["encoding"].as_str(), c["schemaEncoding"].as_str()), (Some("protobuf"), Some("protobuf")));
            let data = BASE64_STANDARD.decode(c["schema"].as_str().unwrap()).expect("base64 schema");
            let pool = DescriptorPool::decode(data.as_slice()).expect("a FileDescriptorSet");
            let name = c["schemaName"].as_str().unwrap();
            let desc = pool.get_message_by_name(name).unwrap_or_else(|| panic!("schema names {name}"));
            let id = self.subscriptions.len() as u32 + 1;
            self.subscriptions.insert(id, (c["topic"].as_str().unwrap().to_string(), desc));
            list.push(serde_json::json!({"id": id, "channelId": c["id"]}));
        }
        list.sort_by_key(|s| self.subscriptions[&(s["id"].as_u64().unwrap() as u32)].0 == topic::STATE);
        let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": list}).to_string();
        self.ws.send(Message::Text(subscribe.into())).expect("send subscribe");
    }

    /// Reads until the run's result arrives; everything received, in order.
    fn read_to_result(&mut self) -> Vec<Received> {
        let mut out = Vec::new();
        loop {
            let frame = self.ws.read().expect("read from the live view before the run's result");
            if let Some(r) = self.take(frame) {
                let last = r.topic == topic::RESULT;
                out.push(r);
                if last {
                    let _ = self.ws.close(None);
                    return out;
                }
            }
        }
    }
}

/// The messages of `topic`.
fn of<'a>(received: &'a [Received], wanted: &str) -> Vec<&'a Received> {
    received.iter().filter(|r| r.topic == wanted).collect()
}

/// A live view (and a file, if `path`) of the OctArm at 500 Hz at a free port, with a box in its scene.
fn live_setup(path: Option<&std::path::Path>, backlog: usize, backpressure: Backpressure) -> LogSetup {
    let robot = wholearm::robot::Robot::from_file("scenarios/robots/octarm.toml").unwrap();
    let pillar = wholearm::world::Obstacle {
        name: "pillar".into(),
        shape: wholearm::world::ObstacleShape::Box { half_extents: nalgebra::Vector3::new(0.05, 0.05, 0.3) },
        pose: nalgebra::Isometry3::translation(0.3, 0.0, 0.3),
    };
    // A long linger: a viewer starved of CPU by the tests beside it may still be draining its backlog at the end
    // (the server stops as soon as it has read the result and gone).
    let live = LiveSetup { backlog, linger: Duration::from_secs(60), ..LiveSetup::at("127.0.0.1:0".parse().unwrap()) };
    LogSetup {
        path: path.map(|p| p.to_path_buf()),
        live: Some(live),
        scenario: "live".into(),
        obstacles: vec![pillar],
        backpressure,
        ..LogSetup::new(robot, 0.002)
    }
}

/// Tick `k` of a synthetic run: t = k·dt, the first section bending a little more each tick.
fn tick(k: usize, robot: &wholearm::robot::Robot) -> TickRecord {
    let mut r = TickRecord { t: k as f64 * 0.002, phase: if k < 100 { "reach" } else { "hold" }, ..Default::default() };
    r.n = robot.section_count();
    for (j, s) in r.shapes[..r.n].iter_mut().enumerate() {
        *s = wholearm::kinematics::Shape { s: 0.3, kx: if j == 0 { 0.001 * k as f64 } else { 0.0 }, ky: 0.0 };
    }
    r
}

/// A viewer that connects before the run gets every tick, in order at the control period, and the messages that
/// were logged before it subscribed (limits, obstacles: latched), all decoded with the advertised schemas; the
/// file has every tick too.
#[test]
fn a_viewer_gets_every_tick_decoded_with_the_advertised_schemas() {
    let dir = tempdir("live-viewer");
    let path = dir.join("log.mcap");
    let setup = live_setup(Some(&path), 1 << 16, Backpressure::Wait);
    let robot = setup.robot.clone();
    let recorder = Recorder::start(setup).unwrap();
    let port = recorder.live_addr().expect("a live view").port();
    assert_ne!(port, 0, "the port taken is reported");
    let (tx, rx) = mpsc::channel();
    let viewer = std::thread::spawn(move || {
        let mut v = Viewer::connect(port);
        v.subscribe_until(topic::STATE);
        tx.send(()).unwrap();
        v.read_to_result()
    });
    rx.recv_timeout(Duration::from_secs(30)).expect("the viewer subscribed");
    assert!(recorder.wait_for_viewer(Duration::from_secs(30)), "the subscription is seen");
    let ticks = 600;
    for k in 0..ticks {
        recorder.record(&tick(k, &robot));
    }
    let stats = recorder.finish(None).unwrap();
    let received = viewer.join().expect("the viewer read to the result");
    assert_eq!((stats.ticks, stats.dropped), (ticks as u64, 0));
    let states = of(&received, topic::STATE);
    assert_eq!(states.len(), ticks, "every tick reached the viewer");
    let t0 = states[0].log_time;
    for (k, s) in states.iter().enumerate() {
        let t = s.message.get_field_by_name(state::T).and_then(|v| v.as_f64()).unwrap();
        assert!((t - k as f64 * 0.002).abs() < 1e-12, "tick {k}: t = {t}");
        let dt_ns = (s.log_time - t0) as f64 - k as f64 * 2e6;
        assert!(dt_ns.abs() <= 1.0, "tick {k}: log time {} ns after the first", s.log_time - t0);
    }
    let phase = |s: &Received| s.message.get_field_by_name(state::PHASE).unwrap().as_str().unwrap().to_string();
    assert_eq!((phase(states[0]), phase(states[ticks - 1])), ("reach".to_string(), "hold".to_string()));
    assert_eq!(of(&received, topic::COMMAND).len(), ticks);
    assert_eq!(of(&received, topic::ARM).len(), ticks / 10, "a 3-D frame every tenth tick at 500 Hz");
    let limits = of(&received, topic::LIMITS);
    // Latched: sent to a viewer that came after them, at least once (twice if it subscribed just as they were
    // logged: crates/log/src/live.rs).
    assert!((1..=2).contains(&limits.len()), "the limits reach the viewer: {}", limits.len());
    let max = limits[0].message.get_field_by_name("max").unwrap();
    assert_eq!(max.as_list().unwrap().len(), robot.actuator_count());
    let obstacles = of(&received, topic::OBSTACLES);
    assert!((1..=2).contains(&obstacles.len()), "so do the obstacles: {}", obstacles.len());
    let entities = obstacles[0].message.get_field_by_name("entities").unwrap();
    let id = entities.as_list().unwrap()[0].as_message().unwrap().get_field_by_name("id").unwrap();
    assert_eq!(id.as_str(), Some("pillar"));
    let result = of(&received, topic::RESULT);
    assert_eq!(result[0].message.get_field_by_name("verdict").unwrap().as_str(), Some("interrupted"));
    let review = wholearm::review::review_file(&path).unwrap();
    assert_eq!((review.ticks, review.finished), (ticks, true), "the file has every tick");
}

/// A loop that drops records at a full queue (a real-time loop) and has no file: every tick either reached the
/// viewer or was counted as dropped, and the count is in the result the viewer gets.
#[test]
fn every_tick_reaches_the_viewer_or_the_drop_count() {
    let mut setup = live_setup(None, 1 << 16, Backpressure::Drop);
    setup.queue = 8;
    let robot = setup.robot.clone();
    let recorder = Recorder::start(setup).unwrap();
    assert!(recorder.path().is_none());
    let port = recorder.live_addr().unwrap().port();
    let viewer = std::thread::spawn(move || {
        let mut v = Viewer::connect(port);
        v.subscribe_until(topic::STATE);
        v.read_to_result()
    });
    assert!(recorder.wait_for_viewer(Duration::from_secs(30)));
    let ticks = 3000;
    for k in 0..ticks {
        recorder.record(&tick(k, &robot));
    }
    let dropped = recorder.dropped();
    let stats = recorder.finish(None).unwrap();
    let received = viewer.join().unwrap();
    let states = of(&received, topic::STATE).len() as u64;
    assert_eq!(stats.dropped, dropped);
    assert_eq!(states + dropped, ticks as u64, "{states} received, {dropped} dropped of {ticks}");
    assert_eq!(stats.ticks, states);
    assert!(dropped > 0, "a queue of 8 records filled by a loop that never waits drops some");
    let result = of(&received, topic::RESULT)[0];
    assert_eq!(result.message.get_field_by_name("dropped").unwrap().as_u64(), Some(dropped));
    assert_eq!(stats.bytes, 0, "no file");
}

/// One viewer stalls (subscribed, then reads nothing) and another disconnects mid-run, with a small backlog:
/// the run goes on at the writer's pace, the file has every tick, the stalled viewer stays connected and gets
/// what its backlog kept, in order, once it reads again.
#[test]
fn a_stalled_or_vanished_viewer_neither_blocks_the_run_nor_costs_the_log() {
    let dir = tempdir("live-stall");
    let path = dir.join("log.mcap");
    let mut setup = live_setup(Some(&path), 16, Backpressure::Wait);
    // The stalled viewer stays connected: the server lingers its full time for it, and then cuts it off.
    setup.live.as_mut().unwrap().linger = Duration::from_millis(500);
    let robot = setup.robot.clone();
    let recorder = Recorder::start(setup).unwrap();
    let port = recorder.live_addr().unwrap().port();
    let mut stalled = Viewer::connect(port);
    stalled.subscribe_until(topic::STATE);
    let mut leaving = Viewer::connect(port);
    leaving.subscribe_until(topic::STATE);
    assert!(recorder.wait_for_viewer(Duration::from_secs(30)));
    // Up to a 2 s stretch of run, then the leaving viewer goes; the stalled one is never read during the run.
    let ticks = 6000;
    let (done_tx, done_rx) = mpsc::channel();
    let writer = std::thread::spawn(move || {
        for k in 0..ticks {
            recorder.record(&tick(k, &robot));
            if k == 1000 {
                drop(leaving.ws.get_mut().shutdown(std::net::Shutdown::Both));
            }
        }
        let connected = recorder.viewers();
        let stats = recorder.finish(None);
        done_tx.send(()).unwrap();
        (connected, stats)
    });
    // A hang guard, not a speed claim: a run held up by its viewers would never end.
    done_rx.recv_timeout(Duration::from_secs(120)).expect("the run ended while a viewer stalled");
    let (connected, stats) = writer.join().unwrap();
    let stats = stats.unwrap();
    assert_eq!((stats.ticks, stats.dropped), (ticks as u64, 0), "nothing lost on the run's side");
    assert!(connected >= 1, "the stalled viewer was still connected at the end ({connected})");
    let review = wholearm::review::review_file(&path).unwrap();
    assert_eq!(review.ticks, ticks, "the file has every tick");
    // The stalled viewer reads what reached it: ticks in order, no more than were run, until the server stops.
    let mut times = Vec::new();
    while let Ok(frame) = stalled.ws.read() {
        if let Some(r) = stalled.take(frame).filter(|r| r.topic == topic::STATE) {
            times.push(r.log_time);
        }
    }
    eprintln!("the stalled viewer got {} of {ticks} ticks", times.len());
    assert!(times.len() <= ticks);
    assert!(times.windows(2).all(|w| w[0] < w[1]), "in order, none twice");
}

/// An address that is taken is an error naming it, not a panic or a silent run without a view, and the log file
/// an earlier run left where the new one would go is left as it was.
#[test]
fn a_taken_address_is_an_error_naming_it() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr: SocketAddr = taken.local_addr().unwrap();
    let earlier = tempdir("live-taken").join("log.mcap");
    std::fs::write(&earlier, b"an earlier run's log").unwrap();
    let mut setup = live_setup(Some(&earlier), 16, Backpressure::Drop);
    setup.live = Some(LiveSetup::at(addr));
    match Recorder::start(setup) {
        Err(e @ LogError::Live { .. }) => assert!(e.to_string().contains(&addr.to_string()), "{e}"),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("served on a taken address"),
    }
    assert_eq!(std::fs::read(&earlier).unwrap(), b"an earlier run's log");
}

/// `wholearm run SCENARIO --live 127.0.0.1:0 --wait-viewer 60 --realtime`: prints the address, waits for the viewer,
/// serves the run paced to real time with the obstacles and the verdict, and still writes the whole log.
#[test]
fn the_cli_serves_a_run_live() {
    let dir = tempdir("live-cli");
    let text = std::fs::read_to_string("scenarios/reach-pillar.toml").unwrap();
    let robots = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/robots/");
    let text = text.replace("duration = 16.0", "duration = 1.0").replace("\"robots/", &format!("\"{robots}"));
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, &text).unwrap();
    let out = dir.join("out");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .args(["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--live", "127.0.0.1:0", "--wait-viewer", "60", "--realtime"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    let port = loop {
        line.clear();
        assert!(stdout.read_line(&mut line).unwrap() > 0, "the run ended without printing the live address");
        if let Some(rest) = line.strip_prefix("live view at ws://") {
            let addr: SocketAddr = rest.split_whitespace().next().unwrap().parse().unwrap();
            break addr.port();
        }
    };
    let mut viewer = Viewer::connect(port);
    viewer.subscribe_until(topic::STATE);
    let received = viewer.read_to_result();
    let rest: String = stdout.lines().map(|l| l.unwrap() + "\n").collect();
    // A one-second cut of the reach does not reach its target (exit 3: an unexpected verdict); the view is the point.
    let code = child.wait().unwrap().code();
    assert!(matches!(code, Some(0 | 3)), "exit {code:?}: {rest}");
    assert!(rest.contains("a viewer subscribed: running"), "{rest}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let result = of(&received, topic::RESULT)[0];
    assert_eq!(result.message.get_field_by_name("verdict").unwrap().as_str(), summary["verdict"].as_str());
    // Latched: at least once, twice if the viewer subscribed just as the run logged them (crates/log/src/live.rs).
    assert!((1..=2).contains(&of(&received, topic::OBSTACLES).len()), "{}", of(&received, topic::OBSTACLES).len());
    assert!(!of(&received, topic::STATE).is_empty() && !of(&received, topic::ARM).is_empty());
    let (sim, wall) = (summary["sim_time"].as_f64().unwrap(), summary["wall_time"].as_f64().unwrap());
    assert!(wall >= 0.95 * sim, "paced to real time: {wall} s of wall time for {sim} s of run");
    let review = wholearm::review::review_file(&out.join("log.mcap")).unwrap();
    assert_eq!(review.ticks as f64, (sim * 500.0).round(), "the log has every tick");
}

/// The C ABI's live view: every tick of a C-style loop reaches the viewer or the drop count `wa_live_stop`
/// reports; bad arguments are codes with a text.
#[test]
fn the_c_abi_serves_its_ticks_live() {
    use std::ffi::CString;
    use wholearm::ffi::*;
    let robot = CString::new("scenarios/robots/octarm.toml").unwrap();
    let mut c: *mut WaController = std::ptr::null_mut();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, robot.as_ptr(), std::ptr::null(), &mut c) }, WA_OK);
    let bad = CString::new("localhost").unwrap();
    assert_eq!(unsafe { wa_live_start(c, bad.as_ptr(), 0.002, std::ptr::null_mut()) }, WA_ERR_INVALID);
    let addr = CString::new("127.0.0.1:0").unwrap();
    assert_eq!(unsafe { wa_live_start(c, addr.as_ptr(), f64::NAN, std::ptr::null_mut()) }, WA_ERR_INVALID);
    let mut port = 0u16;
    assert_eq!(unsafe { wa_live_start(c, addr.as_ptr(), 0.002, &mut port) }, WA_OK);
    assert_ne!(port, 0);
    let viewer = std::thread::spawn(move || {
        let mut v = Viewer::connect(port);
        v.subscribe_until(topic::STATE);
        v.read_to_result()
    });
    assert_eq!(unsafe { wa_live_wait_viewer(c, -1.0) }, WA_ERR_INVALID);
    assert_eq!(unsafe { wa_live_wait_viewer(c, 60.0) }, 1, "the viewer subscribed");
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    assert_eq!(unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) }, WA_OK);
    let target = [0.1, 0.05, 0.6];
    assert_eq!(unsafe { wa_set_tip_position(c, target.as_ptr()) }, WA_OK);
    let mut rates = vec![0.0; m];
    // Few enough ticks that their messages fit the viewer's backlog (1024) even if it reads slowly: what it does
    // not get is then only what the recorder dropped.
    let ticks = 200;
    for _ in 0..ticks {
        let code = unsafe {
            wa_tick(c, q.as_ptr(), m, 0.0, 0.002, 0.0, std::ptr::null(), rates.as_mut_ptr(), m, std::ptr::null_mut())
        };
        assert!(code >= 0, "tick: {code}");
        for (x, r) in q.iter_mut().zip(&rates) {
            *x += r * 0.002;
        }
    }
    let mut dropped = u64::MAX;
    assert_eq!(unsafe { wa_live_stop(c, &mut dropped) }, WA_OK);
    unsafe { wa_controller_free(c) };
    let received = viewer.join().unwrap();
    let states = of(&received, topic::STATE);
    assert_eq!(states.len() as u64 + dropped, ticks, "{} received, {dropped} dropped", states.len());
    let last = states.last().unwrap().message.get_field_by_name(state::T).unwrap().as_f64().unwrap();
    assert!((last - ticks as f64 * 0.002).abs() < 1e-9 || dropped > 0, "time is the sum of the ticks' dt: {last}");
}

/// A fresh directory under the target directory for one test.
fn tempdir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
