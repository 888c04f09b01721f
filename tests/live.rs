//! The live view: a Foxglove WebSocket client (tungstenite) on loopback subscribes to
//! `/plan/inputs` and receives what the recorder logs, while the MCAP file is still written.
//!
//! Needs the `live` feature: `cargo test --features live --test live`.

use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sensitivity_tubes::Error;
use sensitivity_tubes::record::{PlanTrace, Recorder, TubeBounds, sim_ns};
use serde_json::{Value, json};
use tungstenite::client::ClientRequestBuilder;
use tungstenite::{Message, WebSocket};

/// A fresh, empty directory under Cargo's per-target temp dir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("live_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// The whole test gives up after this long, so it never hangs.
const DEADLINE: Duration = Duration::from_secs(4);

/// Connects on `addr` offering the SDK's WebSocket subprotocol; reads time out after 50 ms.
fn connect(addr: SocketAddr) -> WebSocket<TcpStream> {
    let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    stream
        .set_write_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let request = ClientRequestBuilder::new(format!("ws://{addr}").parse().unwrap())
        .with_sub_protocol("foxglove.sdk.v1");
    let (ws, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        "foxglove.sdk.v1"
    );
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    ws
}

/// The next message, `None` when none came within the read timeout.
fn next(ws: &mut WebSocket<TcpStream>) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
        {
            None
        }
        Err(e) => panic!("WebSocket read failed: {e}"),
    }
}

/// Reads text messages until one with `"op": op` arrives (before the deadline).
fn expect_op(ws: &mut WebSocket<TcpStream>, op: &str, start: Instant) -> Value {
    while start.elapsed() < DEADLINE {
        if let Some(Message::Text(text)) = next(ws) {
            let v: Value = serde_json::from_str(text.as_str()).expect("JSON control message");
            if v["op"] == op {
                return v;
            }
        }
    }
    panic!("no {op} message within {DEADLINE:?}");
}

#[test]
fn subscribed_client_receives_plan_inputs() {
    let start = Instant::now();
    let dir = scratch("subscribe");
    let path = dir.join("run.mcap");
    let mut rec = Recorder::create(&path).unwrap();
    let addr = rec.serve_live("127.0.0.1", 0).unwrap();
    assert!(addr.ip().is_loopback());
    assert_ne!(addr.port(), 0);

    let mut ws = connect(addr);
    let info = expect_op(&mut ws, "serverInfo", start);
    assert_eq!(info["name"], "sensitivity_tubes");
    let advertise = expect_op(&mut ws, "advertise", start);
    let channels = advertise["channels"].as_array().expect("channels");
    let inputs = channels
        .iter()
        .find(|c| c["topic"] == "/plan/inputs")
        .unwrap_or_else(|| panic!("/plan/inputs not advertised: {advertise}"));
    assert_eq!(inputs["encoding"], "protobuf");
    assert_eq!(inputs["schemaName"], "inputtubesample.InputTubeSample");
    let channel_id = inputs["id"].as_u64().unwrap();

    const SUB: u32 = 7;
    let subscribe =
        json!({"op": "subscribe", "subscriptions": [{"id": SUB, "channelId": channel_id}]});
    ws.send(Message::text(subscribe.to_string())).unwrap();

    // The server applies the subscription asynchronously (no acknowledgement in the protocol):
    // log one sample at a time, on increasing times, until one arrives.
    let v = [0.5];
    let limit = [2.0];
    let tubes = TubeBounds {
        box_upper: &v,
        box_lower: &v,
        sq_upper: &v,
        sq_lower: &v,
        ell_upper: &v,
        ell_lower: &v,
    };
    let mut logged = 0u64;
    let mut received = None;
    'outer: while start.elapsed() < DEADLINE {
        let t = [0.01 * logged as f64];
        rec.plan(&PlanTrace {
            t: &t,
            nu: 1,
            u: &v,
            u_tubes: tubes,
            limit: &limit,
            limit_lower: None,
            nx: 1,
            x: &v,
            x_tubes: tubes,
        })
        .unwrap();
        logged += 1;
        while let Some(m) = next(&mut ws) {
            if let Message::Binary(b) = m
                && b.len() >= 13
                && b[0] == 1
                && u32::from_le_bytes(b[1..5].try_into().unwrap()) == SUB
            {
                received = Some((u64::from_le_bytes(b[5..13].try_into().unwrap()), b.len()));
                break 'outer;
            }
        }
    }
    let (log_time, len) = received.expect("no message data for the subscription");
    // Stamped on the recorder's clock, one of the samples logged, with a protobuf payload.
    assert!((0..logged).any(|k| log_time == sim_ns(0.01 * k as f64)));
    assert!(len > 13);

    // `finish` stops the server (the client is closed) and leaves the MCAP file in place.
    let summary = rec.finish().unwrap();
    assert_eq!(summary.counts["/plan/inputs"], logged);
    assert!(path.is_file());
    assert!(std::fs::metadata(&path).unwrap().len() > 0);
    let mut closed = false;
    while start.elapsed() < DEADLINE {
        match ws.read() {
            Ok(Message::Close(_)) | Err(tungstenite::Error::ConnectionClosed) => closed = true,
            Ok(_) => continue,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) =>
            {
                continue;
            }
            Err(_) => closed = true,
        }
        break;
    }
    assert!(closed, "the client was not disconnected by finish");
    assert!(start.elapsed() < Duration::from_secs(5));
}

#[test]
fn port_in_use_and_second_server_are_typed_errors() {
    let dir = scratch("errors");
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let mut rec = Recorder::create(dir.join("run.mcap")).unwrap();
    assert_eq!(
        rec.serve_live("127.0.0.1", port),
        Err(Error::Io {
            what: "live view",
            kind: ErrorKind::AddrInUse
        })
    );
    rec.serve_live("127.0.0.1", 0).unwrap();
    assert_eq!(
        rec.serve_live("127.0.0.1", 0),
        Err(Error::Io {
            what: "live view",
            kind: ErrorKind::AlreadyExists
        })
    );
    // Dropped unfinished: the server stops and the file is left as `.partial`.
    let partial = rec.partial_path();
    drop(rec);
    assert!(partial.is_file());
}
