//! Starting a studio for the tests, on 127.0.0.1 port 0.

#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::mpsc;

use fringe_studio::source::{CameraSettings, SimParams, SimSource};
use fringe_studio::{Rig, paths::Roots, start};

/// A studio serving on a thread of its own.
pub struct Studio {
    /// Bound address.
    pub addr: SocketAddr,
    /// Page URL.
    pub url: String,
    /// The scans folder.
    pub scans: PathBuf,
    /// Keeps the folders alive.
    pub dir: tempfile::TempDir,
}

/// Starts a studio on the simulated rig with a `width × height` camera (`token` when exposed).
pub fn studio(width: u32, height: u32, token: Option<&str>) -> Studio {
    let dir = tempfile::tempdir().unwrap();
    let scans = dir.path().join("scans");
    let params = SimParams { width, height, ..SimParams::default() };
    let rig = Rig::Sim(Box::new(SimSource::new(params, CameraSettings::default()).unwrap()));
    let roots = Roots::new(&scans, None).unwrap();
    let token = token.map(str::to_owned);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let running = start("127.0.0.1:0".parse().unwrap(), token, roots, rig).await.unwrap();
            tx.send((running.addr, running.url.clone())).unwrap();
            running.wait().await.unwrap();
        });
    });
    let (addr, url) = rx.recv().unwrap();
    Studio { addr, url, scans: scans.canonicalize().unwrap(), dir }
}

/// Sends `request` (raw HTTP/1.1 text) and returns the status code and body.
pub fn raw_http(addr: SocketAddr, request: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let text = String::from_utf8_lossy(&buf);
    let status = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = match buf.windows(4).position(|w| w == b"\r\n\r\n") {
        Some(i) => buf[i + 4..].to_vec(),
        None => Vec::new(),
    };
    (status, body)
}

/// A GET of `path` with the given `Host` header (none when `None`).
pub fn get_with_host(addr: SocketAddr, path: &str, host: Option<&str>) -> (u16, Vec<u8>) {
    let host = host.map(|h| format!("Host: {h}\r\n")).unwrap_or_default();
    raw_http(addr, &format!("GET {path} HTTP/1.1\r\n{host}Connection: close\r\n\r\n"))
}
