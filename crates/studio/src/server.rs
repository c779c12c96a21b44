//! The HTTP + WebSocket server: embedded page, guarded routes, one WebSocket per page.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, Request as HttpRequest, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde_json::{Value, json};
use tokio::sync::mpsc;

use crate::error::StudioError;
use crate::guard::Guard;
use crate::paths::{Roots, resolve};
use crate::source::{CameraSettings, FrameSource, SimParams, SimSource, histogram};
use crate::wire::{self, Request};
use crate::{ftp_view, scan};

/// Largest map width sent to the page, pixels.
const MAP_WIDTH: usize = 640;
/// Most points sent to the 3-D view.
const CLOUD_POINTS: usize = 400_000;

/// The camera behind the live view and the scans.
pub enum Rig {
    /// The simulated rig (its parameters can be changed from the page).
    Sim(Box<SimSource>),
    /// Another frame source (a capture folder, a real camera).
    Other(Box<dyn FrameSource>),
}

impl Rig {
    fn source(&mut self) -> &mut dyn FrameSource {
        match self {
            Rig::Sim(s) => s.as_mut(),
            Rig::Other(o) => o.as_mut(),
        }
    }
}

/// Shared state of a running studio.
pub struct Shared {
    /// Who may connect.
    pub guard: Guard,
    /// The folders.
    pub roots: Roots,
    /// The camera.
    pub rig: Mutex<Rig>,
    /// A scan is running.
    pub busy: AtomicBool,
}

/// The router of a studio with state `shared`.
pub fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/app.js", get(|| async { asset("text/javascript", crate::assets::APP_JS) }))
        .route("/style.css", get(|| async { asset("text/css", crate::assets::STYLE_CSS) }))
        .route("/api/history", get(history))
        .route("/files/{scan}/{*file}", get(file))
        .route("/ws", get(ws))
        .layer(middleware::from_fn_with_state(shared.clone(), check))
        .with_state(shared)
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

fn refuse(status: StatusCode, message: String) -> Response {
    eprintln!("studio: {message}");
    (status, message).into_response()
}

/// Host and token checks on every request.
async fn check(State(s): State<Arc<Shared>>, req: HttpRequest, next: Next) -> Response {
    let h = req.headers();
    let host = h.get(header::HOST).and_then(|v| v.to_str().ok());
    if let Err(e) = s.guard.check_host(host) {
        return refuse(StatusCode::FORBIDDEN, e.to_string());
    }
    let cookie = h.get(header::COOKIE).and_then(|v| v.to_str().ok());
    if let Err(e) = s.guard.check_token(req.uri().query(), cookie) {
        return refuse(StatusCode::UNAUTHORIZED, e.to_string());
    }
    let mut resp = next.run(req).await;
    let hd = resp.headers_mut();
    hd.insert("x-content-type-options", "nosniff".parse().expect("valid header"));
    hd.insert("x-frame-options", "DENY".parse().expect("valid header"));
    if let Some(t) = s.guard.token()
        && let Ok(v) = format!("fringe_token={t}; Path=/; HttpOnly; SameSite=Strict").parse()
    {
        hd.insert(header::SET_COOKIE, v);
    }
    resp
}

async fn index() -> Response {
    asset("text/html; charset=utf-8", crate::assets::index_html())
}

async fn history(State(s): State<Arc<Shared>>) -> Response {
    axum::Json(json!(scan::history(&s.roots.scans))).into_response()
}

/// Downloads a file of a scan (PLY, NPY, PNG, JSON), only inside the scans folder.
async fn file(
    State(s): State<Arc<Shared>>,
    UrlPath((scan, file)): UrlPath<(String, String)>,
) -> Response {
    let path = match s.roots.scan_path(&scan).and_then(|d| resolve(&d, &file)) {
        Ok(p) => p,
        Err(e @ StudioError::OutsideRoots(_)) => {
            return refuse(StatusCode::FORBIDDEN, e.to_string());
        }
        Err(e) => return refuse(StatusCode::NOT_FOUND, e.to_string()),
    };
    let kind = match path.extension().and_then(|e| e.to_str()) {
        Some("ply") => "application/octet-stream",
        Some("npy") => "application/octet-stream",
        Some("png") => "image/png",
        Some("json") => "application/json",
        Some("toml") => "text/plain; charset=utf-8",
        _ => return refuse(StatusCode::FORBIDDEN, format!("{file}: not a result file")),
    };
    let read = {
        let p = path.clone();
        tokio::task::spawn_blocking(move || std::fs::read(p)).await
    };
    match read.unwrap_or_else(|e| Err(std::io::Error::other(e))) {
        Ok(bytes) => {
            let name =
                path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let disp = format!("attachment; filename=\"{scan}-{name}\"");
            Response::builder()
                .header(header::CONTENT_TYPE, kind)
                .header(header::CONTENT_DISPOSITION, disp)
                .body(Body::from(bytes))
                .unwrap_or_else(|_| StatusCode::INTERNAL_SERVER_ERROR.into_response())
        }
        Err(e) => refuse(StatusCode::NOT_FOUND, format!("{}: {e}", path.display())),
    }
}

async fn ws(State(s): State<Arc<Shared>>, headers: HeaderMap, up: WebSocketUpgrade) -> Response {
    let origin = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok());
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
    if let Err(e) = s.guard.check_origin(origin, host) {
        return refuse(StatusCode::FORBIDDEN, e.to_string());
    }
    up.max_message_size(wire::MAX_TEXT).on_upgrade(move |socket| session(socket, s))
}

/// Something to send to the page.
enum Out {
    Text(Value),
    Binary(Vec<u8>),
    /// A live frame (sent like `Binary`, then the next one may be grabbed).
    Frame(Vec<u8>),
}

/// One page's WebSocket: requests in, answers and live frames out.
async fn session(mut socket: WebSocket, s: Arc<Shared>) {
    let (tx, mut rx) = mpsc::unbounded_channel::<Out>();
    let in_flight = Arc::new(AtomicBool::new(false));
    let mut live: Option<tokio::time::Interval> = None;
    let mut pattern = 0usize;
    loop {
        tokio::select! {
            msg = socket.recv() => {
                let Some(Ok(msg)) = msg else { break };
                match msg {
                    Message::Text(t) => match wire::parse(t.as_str()) {
                        Ok(Request::Live { on, fps }) => {
                            live = match live_interval(on, fps) {
                                Ok(i) => i,
                                Err(e) => { report(&tx, &e); live }
                            };
                        }
                        Ok(req) => handle(req, &s, &tx),
                        Err(e) => report(&tx, &e),
                    },
                    Message::Binary(_) => report(&tx, &StudioError::Malformed("binary messages are not accepted".into())),
                    Message::Close(_) => break,
                    _ => {}
                }
            }
            Some(out) = rx.recv() => {
                let m = match out {
                    Out::Text(v) => Message::Text(v.to_string().into()),
                    Out::Binary(b) => Message::Binary(b.into()),
                    Out::Frame(b) => { in_flight.store(false, Ordering::Release); Message::Binary(b.into()) }
                };
                if socket.send(m).await.is_err() { break; }
            }
            _ = tick(&mut live) => {
                if !in_flight.swap(true, Ordering::AcqRel) {
                    grab_live(&s, &tx, &in_flight, pattern);
                    pattern = pattern.wrapping_add(1);
                }
            }
        }
    }
}

async fn tick(live: &mut Option<tokio::time::Interval>) {
    match live {
        Some(i) => {
            i.tick().await;
        }
        None => std::future::pending::<()>().await,
    }
}

fn live_interval(on: bool, fps: f64) -> Result<Option<tokio::time::Interval>, StudioError> {
    if !on {
        return Ok(None);
    }
    if !(fps.is_finite() && (1.0..=30.0).contains(&fps)) {
        return Err(StudioError::param("fps", format!("must be 1..=30 (got {fps})")));
    }
    let mut i = tokio::time::interval(Duration::from_secs_f64(1.0 / fps));
    i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    Ok(Some(i))
}

fn report(tx: &mpsc::UnboundedSender<Out>, e: &StudioError) {
    eprintln!("studio: error: {e}");
    let _ = tx.send(Out::Text(json!({"type": "error", "message": e.to_string()})));
}

/// Runs `f` on the blocking pool, sending its error to the page.
fn work(
    tx: &mpsc::UnboundedSender<Out>,
    f: impl FnOnce(&mpsc::UnboundedSender<Out>) -> Result<(), StudioError> + Send + 'static,
) {
    let tx = tx.clone();
    tokio::task::spawn_blocking(move || {
        if let Err(e) = f(&tx) {
            report(&tx, &e);
        }
    });
}

fn grab_live(
    s: &Arc<Shared>,
    tx: &mpsc::UnboundedSender<Out>,
    in_flight: &Arc<AtomicBool>,
    k: usize,
) {
    let (s, tx2, flag) = (s.clone(), tx.clone(), in_flight.clone());
    tokio::task::spawn_blocking(move || {
        let frame = {
            let Ok(mut rig) = s.rig.lock() else { return };
            let src = rig.source();
            let n = src.info().patterns.max(1);
            src.grab(k % n)
        };
        match frame {
            Ok(f) => {
                let _ = tx2.send(Out::Frame(frame_message("frame", &f)));
            }
            Err(e) => {
                flag.store(false, Ordering::Release);
                report(&tx2, &e);
            }
        }
    });
}

/// A camera frame for the page: the histogram of every pixel, the pixels subsampled to at most
/// [`MAP_WIDTH`] columns (the width the page draws them at).
fn frame_message(kind: &str, f: &crate::source::Frame) -> Vec<u8> {
    let (hist, sat) = histogram(&f.pixels);
    let step = f.width.div_ceil(MAP_WIDTH).max(1);
    let (w, h) = (f.width.div_ceil(step), f.height.div_ceil(step));
    let mut px = Vec::with_capacity(w * h);
    for row in f.pixels.chunks_exact(f.width).step_by(step) {
        px.extend(row.iter().step_by(step));
    }
    let header = json!({"kind": kind, "width": w, "height": h, "sensor": [f.width, f.height],
                        "pattern": f.pattern, "histogram": hist.to_vec(), "saturated": sat});
    wire::binary(&header, &px)
}

fn state(s: &Shared) -> Result<Value, StudioError> {
    let rig = s.rig.lock().map_err(|_| StudioError::Busy("camera lock poisoned".into()))?;
    let (info, camera, sim) = match &*rig {
        Rig::Sim(src) => (src.info(), src.camera(), Some(src.params().clone())),
        Rig::Other(o) => (o.info(), o.camera(), None),
    };
    Ok(json!({"type": "state", "source": info, "camera": camera, "sim": sim,
              "scans": s.roots.scans, "open": s.roots.open,
              "busy": s.busy.load(Ordering::Acquire)}))
}

fn handle(req: Request, s: &Arc<Shared>, tx: &mpsc::UnboundedSender<Out>) {
    let s = s.clone();
    match req {
        Request::Hello => work(tx, move |tx| send_state(&s, tx)),
        Request::Live { .. } => {}
        Request::Camera(c) => work(tx, move |tx| {
            c.check()?;
            s.rig.lock().map_err(|_| busy())?.source().set_camera(c)?;
            send_state(&s, tx)
        }),
        Request::Sim { params } => work(tx, move |tx| set_sim(&s, params, tx)),
        Request::Ftp { frame, window, roi, spectrum } => work(tx, move |tx| {
            let f = s.rig.lock().map_err(|_| busy())?.source().grab(frame)?;
            for (kind, header, payload) in ftp_view::run(&f, window, roi, spectrum)? {
                let _ = tx.send(Out::Binary(wire::binary(
                    &json!({"kind": kind, "header": header}),
                    &payload,
                )));
            }
            Ok(())
        }),
        Request::Scan { method } => work(tx, move |tx| run_scan(&s, &method, tx)),
        Request::Map { scan, file } => work(tx, move |tx| {
            let dir = s.roots.scan_path(&scan)?;
            let path = resolve(&dir, &file)?;
            let m = scan::load_map(&dir, &path, MAP_WIDTH)?;
            let header = json!({"kind": "map", "scan": scan, "file": file, "width": m.width,
                                "height": m.height, "units": m.units});
            let _ = tx.send(Out::Binary(wire::binary(&header, &wire::f32_bytes(&m.data))));
            Ok(())
        }),
        Request::Cloud { scan } => work(tx, move |tx| send_cloud(&s, &scan, tx)),
        Request::Pattern { index } => work(tx, move |tx| {
            let mut rig = s.rig.lock().map_err(|_| busy())?;
            let src = rig.source();
            let f = src.grab(index)?;
            if let Some(p) = src.pattern_image(index) {
                let h = json!({"kind": "pattern", "width": p.width, "height": p.height, "pattern": index});
                let _ = tx.send(Out::Binary(wire::binary(&h, &p.data)));
            }
            let _ = tx.send(Out::Binary(frame_message("capture", &f)));
            Ok(())
        }),
        Request::History => work(tx, move |tx| {
            let _ = tx.send(Out::Text(
                json!({"type": "history", "scans": scan::history(&s.roots.scans)}),
            ));
            Ok(())
        }),
    }
}

fn busy() -> StudioError {
    StudioError::Busy("the camera is unavailable (a previous request failed)".into())
}

fn send_state(s: &Shared, tx: &mpsc::UnboundedSender<Out>) -> Result<(), StudioError> {
    let _ = tx.send(Out::Text(state(s)?));
    Ok(())
}

fn set_sim(
    s: &Shared,
    params: SimParams,
    tx: &mpsc::UnboundedSender<Out>,
) -> Result<(), StudioError> {
    params.check()?;
    let camera = {
        let rig = s.rig.lock().map_err(|_| busy())?;
        match &*rig {
            Rig::Sim(src) => src.camera(),
            Rig::Other(_) => {
                return Err(StudioError::param("sim", "the studio is not on the simulated rig"));
            }
        }
    };
    // Trace outside the lock: the live view keeps running on the old rig meanwhile.
    let src = SimSource::new(params, camera)?;
    *s.rig.lock().map_err(|_| busy())? = Rig::Sim(Box::new(src));
    send_state(s, tx)
}

/// Forwards reconstruction progress to the page.
struct PageProgress<'a> {
    tx: &'a mpsc::UnboundedSender<Out>,
    stage: String,
    total: u64,
    /// Start of the current stage, and how long the finished ones took.
    since: std::time::Instant,
    times: Vec<(String, f64)>,
}

impl PageProgress<'_> {
    /// Closes the current stage's timing.
    fn lap(&mut self) {
        if !self.stage.is_empty() {
            self.times.push((self.stage.clone(), self.since.elapsed().as_secs_f64()));
        }
        self.since = std::time::Instant::now();
    }

    /// `stage 0.12 s, …` of the finished stages.
    fn timings(&self) -> String {
        let t: Vec<String> = self.times.iter().map(|(n, s)| format!("{n} {s:.2} s")).collect();
        t.join(", ")
    }
}

impl fringe_recon::pipeline::Progress for PageProgress<'_> {
    fn stage(&mut self, name: &str, total: u64) {
        self.lap();
        self.stage = name.to_owned();
        self.total = total;
        self.set(0);
    }
    fn set(&mut self, done: u64) {
        let _ = self.tx.send(Out::Text(json!({"type": "progress", "stage": self.stage,
                                               "done": done, "total": self.total})));
    }
}

fn run_scan(
    s: &Shared,
    method: &crate::method::Method,
    tx: &mpsc::UnboundedSender<Out>,
) -> Result<(), StudioError> {
    if s.busy.swap(true, Ordering::AcqRel) {
        return Err(StudioError::Busy("a scan is already running".into()));
    }
    let started = std::time::Instant::now();
    let mut p =
        PageProgress { tx, stage: String::new(), total: 0, since: started, times: Vec::new() };
    let result = (|| {
        // Hold the camera for the whole capture, as a real rig would.
        let rig = s.rig.lock().map_err(|_| busy())?;
        let capture = match &*rig {
            Rig::Sim(src) => scan::Capture::Simulated(src.simulator()),
            Rig::Other(_) => match &s.roots.open {
                Some(dir) => scan::Capture::Folder(dir),
                None => return Err(StudioError::param("scan", "no capture folder is open")),
            },
        };
        scan::run(&s.roots.scans, capture, method, &mut p)
    })();
    s.busy.store(false, Ordering::Release);
    p.lap();
    let (name, summary, truth) = result?;
    let dir = s.roots.scan_path(&name)?;
    eprintln!(
        "studio: {name}: {} ({} unwrapping), {} points in {:.2} s ({})",
        summary.method,
        summary.unwrap,
        summary.points,
        started.elapsed().as_secs_f64(),
        p.timings()
    );
    let _ = tx.send(Out::Text(json!({"type": "scan_done", "scan": name,
        "seconds": started.elapsed().as_secs_f64(),
        "summary": {"method": summary.method, "unwrap": summary.unwrap, "points": summary.points,
                    "valid_fraction": summary.valid_fraction, "warnings": summary.warnings,
                    "width": summary.width, "height": summary.height,
                    "truth": truth},
        "files": summary.files, "panels": scan::panels(&dir)})));
    if summary.points > 0 {
        let t = std::time::Instant::now();
        send_cloud(s, &name, tx)?;
        eprintln!("studio: {name}: point cloud read in {:.2} s", t.elapsed().as_secs_f64());
    }
    let _ = tx.send(Out::Text(json!({"type": "history", "scans": scan::history(&s.roots.scans)})));
    Ok(())
}

fn send_cloud(s: &Shared, name: &str, tx: &mpsc::UnboundedSender<Out>) -> Result<(), StudioError> {
    let dir = s.roots.scan_path(name)?;
    let (n, pts) = scan::load_cloud(&dir, CLOUD_POINTS)?;
    let header = json!({"kind": "cloud", "scan": name, "points": n});
    let _ = tx.send(Out::Binary(wire::binary(&header, &wire::f32_bytes(&pts))));
    Ok(())
}

/// A running studio.
pub struct Running {
    /// The bound address.
    pub addr: SocketAddr,
    /// The page URL (with the token when exposed).
    pub url: String,
    handle: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl Running {
    /// Waits until the server stops (it runs until the process ends).
    pub async fn wait(self) -> std::io::Result<()> {
        self.handle.await.map_err(std::io::Error::other)?
    }
}

/// Binds `addr` and serves the studio on the current tokio runtime.
pub async fn start(
    addr: SocketAddr,
    token: Option<String>,
    roots: Roots,
    rig: Rig,
) -> Result<Running, StudioError> {
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|e| StudioError::io(PathBuf::from(addr.to_string()), e))?;
    let addr = listener.local_addr().map_err(|e| StudioError::io(Path::new("socket"), e))?;
    let guard = Guard::new(addr, token);
    let url = guard.url();
    let shared =
        Arc::new(Shared { guard, roots, rig: Mutex::new(rig), busy: AtomicBool::new(false) });
    let app = router(shared);
    let handle = tokio::spawn(async move { axum::serve(listener, app).await });
    Ok(Running { addr, url, handle })
}

/// The default camera settings (re-exported for callers building a [`Rig`]).
pub fn default_camera() -> CameraSettings {
    CameraSettings::default()
}
