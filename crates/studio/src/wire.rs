//! Messages between the page and the server.
//!
//! The page sends JSON text messages ([`Request`]). The server answers with JSON text for
//! state, progress and errors, and with **binary** messages for pixels and points:
//!
//! ```text
//! u32 LE  header length n
//! n bytes header, JSON: {"kind": "frame" | "pattern" | "spectrum" | "wrapped" | "map" | "cloud", ...}
//! rest    payload: u8 pixels (frame, pattern, spectrum, wrapped), f32 LE values (map),
//!         f32 LE x, y, z, quality per point (cloud)
//! ```

use serde::Deserialize;
use serde_json::Value;

use crate::error::StudioError;
use crate::method::{Method, Window};
use crate::source::{CameraSettings, SimParams};

/// Largest text message the server reads, bytes.
pub const MAX_TEXT: usize = 64 * 1024;

/// A request from the page.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Request {
    /// Send the current state.
    Hello,
    /// Start or stop the live view.
    Live {
        /// On or off.
        on: bool,
        /// Frames per second wanted (1–30).
        #[serde(default = "default_fps")]
        fps: f64,
    },
    /// Set exposure and gain.
    Camera(CameraSettings),
    /// Change the simulated rig.
    Sim {
        /// The new parameters.
        params: SimParams,
    },
    /// FTP on one frame: log spectrum, window and wrapped phase.
    Ftp {
        /// Pattern index of the frame (default: 0).
        #[serde(default)]
        frame: usize,
        /// A hand-placed window; `None`: the automatic one.
        #[serde(default)]
        window: Option<Window>,
        /// Region of interest `[x0, y0, x1, y1]`, pixels (end exclusive).
        #[serde(default)]
        roi: Option<[u32; 4]>,
        /// Also send the spectrum (it does not change while the window moves).
        #[serde(default)]
        spectrum: bool,
    },
    /// Run a scan.
    Scan {
        /// The method.
        #[serde(default)]
        method: Method,
    },
    /// Send a map (`.npy`) of a scan as a binary message.
    Map {
        /// Scan folder name.
        scan: String,
        /// File inside it, e.g. `reconstruction/intermediate/order.npy`.
        file: String,
    },
    /// Send a scan's point cloud.
    Cloud {
        /// Scan folder name.
        scan: String,
    },
    /// Send the projected pattern `index` and the frame taken under it.
    Pattern {
        /// Pattern index.
        index: usize,
    },
    /// Send the scan history.
    History,
}

fn default_fps() -> f64 {
    30.0
}

/// Parses a text message.
pub fn parse(text: &str) -> Result<Request, StudioError> {
    if text.len() > MAX_TEXT {
        return Err(StudioError::Malformed(format!(
            "message of {} bytes exceeds the {MAX_TEXT}-byte limit",
            text.len()
        )));
    }
    serde_json::from_str(text).map_err(|e| StudioError::Malformed(e.to_string()))
}

/// A binary message: length-prefixed JSON header, then the payload.
pub fn binary(header: &Value, payload: &[u8]) -> Vec<u8> {
    let h = header.to_string().into_bytes();
    let mut out = Vec::with_capacity(4 + h.len() + payload.len());
    out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(payload);
    out
}

/// Splits a binary message into its header and payload (used by tests and tools).
pub fn split(msg: &[u8]) -> Option<(Value, &[u8])> {
    let n = u32::from_le_bytes(msg.get(..4)?.try_into().ok()?) as usize;
    let header = serde_json::from_slice(msg.get(4..4 + n)?).ok()?;
    Some((header, &msg[4 + n..]))
}

/// Little-endian bytes of `f32` values.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_parse_and_bad_ones_are_errors() {
        assert_eq!(parse(r#"{"type":"hello"}"#).unwrap(), Request::Hello);
        assert!(matches!(
            parse(r#"{"type":"live","on":true}"#).unwrap(),
            Request::Live { on: true, fps } if fps == 30.0
        ));
        for bad in ["", "{", r#"{"type":"nope"}"#, r#"{"type":"live"}"#, "[1,2]"] {
            assert!(matches!(parse(bad), Err(StudioError::Malformed(_))), "{bad}");
        }
        let big = format!(r#"{{"type":"hello","x":"{}"}}"#, "a".repeat(MAX_TEXT));
        assert!(parse(&big).is_err());
    }

    #[test]
    fn binary_round_trip() {
        let h = serde_json::json!({"kind": "frame", "width": 2});
        let m = binary(&h, &[1, 2, 3]);
        assert_eq!(&m[..4], &(h.to_string().len() as u32).to_le_bytes());
        let (h2, p) = split(&m).unwrap();
        assert_eq!(h2, h);
        assert_eq!(p, &[1, 2, 3]);
        assert!(split(&[9, 0, 0, 0, b'{']).is_none());
    }
}
