//! The studio's server against a real HTTP client and a real WebSocket client on 127.0.0.1:
//! the Host and Origin rules, the access token, path traversal, malformed and out-of-range
//! messages, a whole scan checked against the simulator's ground truth, and FTP windows.

mod common;

use std::time::Duration;

use common::{get_with_host, raw_http, studio};
use fringe_studio::wire;
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::{self, Message, client::IntoClientRequest};

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder().http_status_as_error(false).build().new_agent()
}

async fn connect(
    addr: std::net::SocketAddr,
    origin: Option<&str>,
) -> Result<Ws, tungstenite::Error> {
    let mut req = format!("ws://{addr}/ws").into_client_request().unwrap();
    if let Some(o) = origin {
        req.headers_mut().insert("origin", o.parse().unwrap());
    }
    tokio_tungstenite::connect_async(req).await.map(|(ws, _)| ws)
}

async fn send(ws: &mut Ws, v: &str) {
    ws.send(Message::Text(v.to_owned().into())).await.unwrap();
}

/// Next message: `Ok(json)` for text, `Err(bytes)` for binary; panics after `secs`.
async fn recv(ws: &mut Ws, secs: u64) -> Result<Value, Vec<u8>> {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(secs), ws.next())
            .await
            .expect("no message in time")
            .expect("socket closed")
            .expect("socket error");
        match m {
            Message::Text(t) => return Ok(serde_json::from_str(t.as_str()).unwrap()),
            Message::Binary(b) => return Err(b.to_vec()),
            _ => {}
        }
    }
}

/// Waits for the next text message of `kind`, skipping the others.
async fn recv_type(ws: &mut Ws, kind: &str, secs: u64) -> Value {
    loop {
        if let Ok(v) = recv(ws, secs).await
            && v["type"] == kind
        {
            return v;
        }
    }
}

/// Waits for the next binary message of `kind`.
async fn recv_binary(ws: &mut Ws, kind: &str, secs: u64) -> (Value, Vec<u8>) {
    loop {
        if let Err(b) = recv(ws, secs).await {
            let (h, p) = wire::split(&b).expect("well-formed binary message");
            if h["kind"] == kind {
                return (h, p.to_vec());
            }
        }
    }
}

#[test]
fn host_header_must_name_the_bound_address() {
    let s = studio(640, 512, None);
    let host = s.addr.to_string();
    let (code, body) = get_with_host(s.addr, "/", Some(&host));
    assert_eq!(code, 200);
    let page = String::from_utf8_lossy(&body);
    assert!(page.contains("fringe studio"));
    // Everything is served from the binary: no outside URL in the page or its script.
    let (_, js) = get_with_host(s.addr, "/app.js", Some(&host));
    for text in [page.to_string(), String::from_utf8_lossy(&js).to_string()] {
        assert!(
            !text.contains("https://") && !text.contains("http://cdn"),
            "outside URL in an asset"
        );
    }
    let localhost = format!("localhost:{}", s.addr.port());
    assert_eq!(get_with_host(s.addr, "/", Some(&localhost)).0, 200);
    // DNS rebinding: the attacker's name, or another port, or no Host at all.
    for bad in [
        Some(format!("attacker.example:{}", s.addr.port())),
        Some("attacker.example".to_owned()),
        Some(format!("127.0.0.1:{}", s.addr.port() ^ 1)),
        None,
    ] {
        let (code, _) = get_with_host(s.addr, "/", bad.as_deref());
        assert_eq!(code, 403, "Host {bad:?} accepted");
    }
    let (code, _) = get_with_host(s.addr, "/api/history", Some("attacker.example"));
    assert_eq!(code, 403);
}

#[test]
fn exposed_studio_needs_the_token() {
    let s = studio(640, 512, Some("0123456789abcdef"));
    assert!(s.url.ends_with("/?token=0123456789abcdef"));
    let a = agent();
    let base = format!("http://{}", s.addr);
    assert_eq!(a.get(&format!("{base}/")).call().unwrap().status(), 401);
    assert_eq!(a.get(&format!("{base}/?token=wrong")).call().unwrap().status(), 401);
    let ok = a.get(&s.url).call().unwrap();
    assert_eq!(ok.status(), 200);
    let cookie = ok.headers().get("set-cookie").unwrap().to_str().unwrap().to_owned();
    assert!(cookie.starts_with("fringe_token=0123456789abcdef"));
    // The cookie set on the first visit lets the page load its script.
    let js =
        a.get(&format!("{base}/app.js")).header("cookie", "fringe_token=0123456789abcdef").call();
    assert_eq!(js.unwrap().status(), 200);
}

#[test]
fn downloads_stay_inside_the_scans_folder() {
    let s = studio(640, 512, None);
    let host = s.addr.to_string();
    std::fs::write(s.dir.path().join("secret.json"), b"{\"secret\": 42}").unwrap();
    std::fs::create_dir_all(s.scans.join("scan-0001/reconstruction")).unwrap();
    std::fs::write(s.scans.join("scan-0001/reconstruction/reconstruction.json"), b"{}").unwrap();
    let (code, body) =
        get_with_host(s.addr, "/files/scan-0001/reconstruction/reconstruction.json", Some(&host));
    assert_eq!((code, body.as_slice()), (200, &b"{}"[..]));
    for path in [
        "/files/scan-0001/../../secret.json",
        "/files/scan-0001/..%2F..%2Fsecret.json",
        "/files/..%2F/secret.json",
        "/files/scan-0001/%2Fetc%2Fpasswd",
        "/files/scan-0001/reconstruction/..%5C..%5C..%5Csecret.json",
    ] {
        let (code, body) = get_with_host(s.addr, path, Some(&host));
        assert!(code == 403 || code == 404, "{path}: {code}");
        assert!(!String::from_utf8_lossy(&body).contains("42"), "{path} leaked the file");
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(
            s.dir.path().join("secret.json"),
            s.scans.join("scan-0001/link.json"),
        )
        .unwrap();
        let (code, _) = get_with_host(s.addr, "/files/scan-0001/link.json", Some(&host));
        assert_eq!(code, 403);
    }
    // Only result files are served.
    std::fs::write(s.scans.join("scan-0001/notes.sh"), b"rm").unwrap();
    assert_eq!(get_with_host(s.addr, "/files/scan-0001/notes.sh", Some(&host)).0, 403);
    let _ = raw_http;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websocket_origin_is_checked() {
    let s = tokio::task::spawn_blocking(|| studio(640, 512, None)).await.unwrap();
    let own = format!("http://{}", s.addr);
    for bad in [Some("http://attacker.example"), Some("null"), Some("https://127.0.0.1"), None] {
        match connect(s.addr, bad).await {
            Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 403, "{bad:?}"),
            Err(e) => panic!("{bad:?}: unexpected {e}"),
            Ok(_) => panic!("WebSocket from origin {bad:?} accepted"),
        }
    }
    let mut ws = connect(s.addr, Some(&own)).await.unwrap();
    send(&mut ws, r#"{"type":"hello"}"#).await;
    let st = recv_type(&mut ws, "state", 30).await;
    assert_eq!(st["source"]["width"], 640);
    assert_eq!(st["source"]["patterns"], 12);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_get_clear_errors_and_the_server_keeps_going() {
    let s = tokio::task::spawn_blocking(|| studio(640, 512, None)).await.unwrap();
    let mut ws = connect(s.addr, Some(&format!("http://{}", s.addr))).await.unwrap();
    let cases = [
        ("not json", "malformed message"),
        (r#"{"type":"launch_missiles"}"#, "unknown variant"),
        (r#"{"type":"live","on":true,"fps":500}"#, "fps: must be 1..=30"),
        (r#"{"type":"camera","exposure_ms":-1,"gain_db":0}"#, "exposure_ms: must be 0.1..=100"),
        (r#"{"type":"camera","exposure_ms":10,"gain_db":99}"#, "gain_db: must be 0..=24"),
        (r#"{"type":"sim","params":{"steps":2}}"#, "steps: must be 1 (FTP) or 3..=16"),
        (r#"{"type":"sim","params":{"frequencies":[0]}}"#, "frequencies: 0 is out of range"),
        (r#"{"type":"sim","params":{"scene":"moon"}}"#, "unknown scene 'moon'"),
        (r#"{"type":"pattern","index":99}"#, "pattern: 99 is out of range 0..12"),
        (r#"{"type":"map","scan":"..","file":"x.npy"}"#, "outside the studio's folders"),
        (r#"{"type":"map","scan":"/etc","file":"passwd"}"#, "outside the studio's folders"),
        (
            r#"{"type":"ftp","frame":0,"window":{"shape":"hann","center":[9999,0],"radius":[5,5]}}"#,
            "window.center",
        ),
        (r#"{"type":"ftp","frame":0,"roi":[0,0,5000,5000]}"#, "roi:"),
        (
            r#"{"type":"scan","method":{"method":"phase-shift","unwrap":"spiral"}}"#,
            "unknown unwrapping method 'spiral' (one of auto, heterodyne",
        ),
    ];
    for (msg, want) in cases {
        send(&mut ws, msg).await;
        let e = recv_type(&mut ws, "error", 30).await;
        let text = e["message"].as_str().unwrap();
        assert!(text.contains(want), "{msg}: error '{text}' does not say '{want}'");
    }
    let huge = format!(r#"{{"type":"hello","pad":"{}"}}"#, "x".repeat(100_000));
    send(&mut ws, &huge).await;
    // The oversized message closes that socket; a new page still gets answers.
    let mut ws = connect(s.addr, Some(&format!("http://{}", s.addr))).await.unwrap();
    send(&mut ws, r#"{"type":"hello"}"#).await;
    assert_eq!(recv_type(&mut ws, "state", 30).await["source"]["width"], 640);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scan_matches_the_simulator_truth_and_lands_on_disk() {
    let s = tokio::task::spawn_blocking(|| studio(640, 512, None)).await.unwrap();
    let mut ws = connect(s.addr, Some(&format!("http://{}", s.addr))).await.unwrap();
    send(
        &mut ws,
        &json!({"type": "scan", "method": {"method": "phase-shift", "unwrap": "heterodyne"}})
            .to_string(),
    )
    .await;
    let mut stages = Vec::new();
    let done = loop {
        let v = recv(&mut ws, 120).await.expect("text before the cloud");
        match v["type"].as_str() {
            Some("progress") => stages.push(v["stage"].as_str().unwrap().to_owned()),
            Some("scan_done") => break v,
            Some("error") => panic!("scan failed: {}", v["message"]),
            _ => {}
        }
    };
    for st in ["capturing", "loading frames", "decoding", "triangulating"] {
        assert!(stages.iter().any(|x| x == st), "no progress for stage {st}: {stages:?}");
    }
    let sum = &done["summary"];
    let truth = &sum["truth"];
    // Ground truth of the simulator: sub-0.2 mm depth and (almost) no wrong fringe orders.
    assert!(truth["rms_depth_error_mm"].as_f64().unwrap() < 0.2, "{truth}");
    assert!(truth["wrong_order_fraction"].as_f64().unwrap() < 0.001, "{truth}");
    let points = sum["points"].as_u64().unwrap() as usize;
    assert!(points > 100_000, "{points} points");
    let (h, payload) = recv_binary(&mut ws, "cloud", 60).await;
    let n = h["points"].as_u64().unwrap() as usize;
    assert_eq!(payload.len(), 16 * n);
    assert!(n > 50_000 && n <= points);
    // Points are metric, around the reference plane at 555 mm.
    let z: Vec<f32> =
        payload.chunks(16).map(|c| f32::from_le_bytes(c[8..12].try_into().unwrap())).collect();
    let mean = z.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
    assert!((450.0..600.0).contains(&mean), "mean z {mean}");
    // On disk: the scan folder with its manifest, the same points in the PLY download.
    let name = done["scan"].as_str().unwrap();
    assert!(s.scans.join(name).join("scan.json").is_file());
    let ply =
        agent().get(&format!("http://{}/files/{name}/reconstruction/points.ply", s.addr)).call();
    let bytes = ply.unwrap().into_body().read_to_vec().unwrap();
    assert_eq!(fringe_recon::io::ply::decode(&bytes).unwrap().len(), points);
    let hist = agent()
        .get(&format!("http://{}/api/history", s.addr))
        .call()
        .unwrap()
        .into_body()
        .read_to_string()
        .unwrap();
    let hist: Value = serde_json::from_str(&hist).unwrap();
    assert_eq!(hist[0]["name"], name);
    // A map of the scan through the WebSocket: the fringe orders are integers.
    send(
        &mut ws,
        &json!({"type": "map", "scan": name, "file": "reconstruction/intermediate/order.npy"})
            .to_string(),
    )
    .await;
    let (h, payload) = recv_binary(&mut ws, "map", 30).await;
    let vals: Vec<f32> =
        payload.chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    assert_eq!(vals.len(), (h["width"].as_u64().unwrap() * h["height"].as_u64().unwrap()) as usize);
    assert!(vals.iter().filter(|v| v.is_finite()).all(|v| v.fract() == 0.0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moving_the_ftp_window_changes_the_wrapped_phase() {
    let s = tokio::task::spawn_blocking(|| studio(640, 512, None)).await.unwrap();
    let mut ws = connect(s.addr, Some(&format!("http://{}", s.addr))).await.unwrap();
    send(&mut ws, r#"{"type":"ftp","frame":0,"spectrum":true}"#).await;
    let (sh, spec) = recv_binary(&mut ws, "spectrum", 60).await;
    assert_eq!(spec.len(), 640 * 512);
    assert_eq!(sh["header"]["width"], 640);
    let (h, auto) = recv_binary(&mut ws, "wrapped", 60).await;
    let win = &h["header"]["window"];
    let (u, v) = (win["center"][0].as_f64().unwrap(), win["center"][1].as_f64().unwrap());
    // The automatic lobe sits on the fringe carrier (vertical fringes: along u, v ≈ 0), and the
    // spectrum is brightest there apart from DC.
    assert!(u > 10.0 && v.abs() < 5.0, "lobe at ({u}, {v})");
    let at = |x: f64, y: f64| spec[(y as usize + 256) * 640 + (x as usize + 320)];
    assert!(at(u, v) > at(u / 2.0, v + 60.0), "lobe not brighter than the background");
    // The same window by hand gives the same phase; a window moved off the lobe another one.
    let same = json!({"type": "ftp", "frame": 0, "window": {"shape": win["shape"], "center": win["center"], "radius": win["radius"]}});
    send(&mut ws, &same.to_string()).await;
    let (_, again) = recv_binary(&mut ws, "wrapped", 60).await;
    let diff = |a: &[u8], b: &[u8]| {
        a.iter().zip(b).filter(|(x, y)| x != y).count() as f64 / a.len() as f64
    };
    assert!(diff(&auto, &again) < 0.01);
    let moved = json!({"type": "ftp", "frame": 0, "window": {"shape": "hann", "center": [u * 0.6, v + 20.0], "radius": win["radius"]}});
    send(&mut ws, &moved.to_string()).await;
    let (h2, other) = recv_binary(&mut ws, "wrapped", 60).await;
    assert!(diff(&auto, &other) > 0.5, "moving the window did not change the phase");
    assert!((h2["header"]["window"]["center"][0].as_f64().unwrap() - u * 0.6).abs() < 1e-3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ftp_scan_on_a_one_frame_rig() {
    let s = tokio::task::spawn_blocking(|| studio(640, 512, None)).await.unwrap();
    let mut ws = connect(s.addr, Some(&format!("http://{}", s.addr))).await.unwrap();
    let params = json!({"scene": "demo", "width": 640, "height": 512, "noise": 1.0, "gamma": 1.0,
                        "frequencies": [73], "steps": 1, "seed": 3});
    send(&mut ws, &json!({"type": "sim", "params": params}).to_string()).await;
    let st = recv_type(&mut ws, "state", 60).await;
    assert_eq!(st["source"]["patterns"], 1);
    // Phase shifting is refused on one frame, with the reason.
    send(&mut ws, r#"{"type":"scan","method":{"method":"phase-shift"}}"#).await;
    let e = recv_type(&mut ws, "error", 60).await;
    assert!(e["message"].as_str().unwrap().contains("phase shifting needs steps >= 3"), "{e}");
    send(&mut ws, r#"{"type":"scan","method":{"method":"ftp","quality":true}}"#).await;
    let done = recv_type(&mut ws, "scan_done", 120).await;
    assert_eq!(done["summary"]["method"], "ftp");
    assert!(done["summary"]["valid_fraction"].as_f64().unwrap() > 0.5, "{done}");
    // The scan folder holds the one frame and the FTP manifest.
    let name = done["scan"].as_str().unwrap();
    let m = std::fs::read_to_string(s.scans.join(name).join("reconstruction/reconstruction.json"))
        .unwrap();
    assert!(m.contains("\"ftp\""));
}
