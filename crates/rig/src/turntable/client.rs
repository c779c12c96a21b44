//! The host side of the controller link over any byte stream.

use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use fringe_protocol::link::{
    self, Answer, FrameDecoder, PROTOCOL_VERSION, Reply, Request, StageConfig, Status,
};

use super::{ControllerInfo, Turntable, TurntableError, deg_to_udeg};

/// Time allowed for a request that does not move the stage.
const QUICK: Duration = Duration::from_secs(2);
/// Time allowed for homing or a move (a full turn at a slow speed, plus settling).
const MOVING: Duration = Duration::from_secs(120);
/// Sends of one request when the controller reports it arrived damaged.
const TRIES: usize = 3;

fn name(request: &Request) -> &'static str {
    match request {
        Request::Hello { .. } => "hello",
        Request::Status => "status",
        Request::Home => "home",
        Request::Goto { .. } => "goto",
        Request::Move { .. } => "move",
        Request::Enable(_) => "enable",
        Request::GetConfig => "get-config",
        Request::SetConfig(_) => "set-config",
        Request::Trigger(_) => "trigger",
        Request::ReadTriggers => "read-triggers",
    }
}

/// A turntable controller reached over byte stream `P` (a serial port, a pty).
///
/// `P`'s reads should time out after a short while (tens of ms) so that deadlines are kept.
#[derive(Debug)]
pub struct LinkTurntable<P> {
    port: P,
    next_id: u16,
    decoder: FrameDecoder,
}

/// Opens the controller on serial port `path` (USB CDC: the baud rate is nominal).
pub fn open_serial(
    path: &str,
) -> Result<LinkTurntable<Box<dyn serialport::SerialPort>>, TurntableError> {
    let port = serialport::new(path, 115_200)
        .timeout(Duration::from_millis(50))
        .open()
        .map_err(|e| TurntableError::Port { port: path.to_string(), message: e.to_string() })?;
    Ok(LinkTurntable::new(port))
}

impl<P: Read + Write> LinkTurntable<P> {
    /// A client over `port`. Ids start at a clock-derived value so that a new session never
    /// repeats the id the controller answered last.
    pub fn new(port: P) -> Self {
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos() ^ d.as_secs() as u32)
            .unwrap_or(1);
        Self { port, next_id: (seed as u16).max(1), decoder: FrameDecoder::new() }
    }

    /// Gives the port back.
    pub fn release(self) -> P {
        self.port
    }

    /// Sends `request` and waits for its reply. When the controller reports an unreadable
    /// frame the request is sent again under the same id (the controller answers a repeated id
    /// from its last reply, so nothing runs twice); replies to other ids are skipped.
    pub fn request(&mut self, request: Request) -> Result<Answer, TurntableError> {
        let what = name(&request);
        let wait = match request {
            Request::Home | Request::Goto { .. } | Request::Move { .. } => MOVING,
            _ => QUICK,
        };
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        let mut wire = [0u8; link::MAX_ENCODED];
        let n = link::encode_request(id, &request, &mut wire)
            .map_err(|_| TurntableError::Unexpected { request: what })?;
        for _ in 0..TRIES {
            self.port.write_all(&wire[..n])?;
            self.port.flush()?;
            match self.await_reply(id, wait)? {
                Some(reply) => {
                    return reply
                        .result
                        .map_err(|error| TurntableError::Controller { request: what, error });
                }
                None => continue,
            }
        }
        Err(TurntableError::Timeout { id, request: what, ms: wait.as_millis() as u64 })
    }

    /// The reply to `id`, or `None` when the controller reported an unreadable frame (ours was
    /// damaged: send again).
    fn await_reply(&mut self, id: u16, wait: Duration) -> Result<Option<Reply>, TurntableError> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 256];
        while Instant::now() < deadline {
            let n = match self.port.read(&mut buf) {
                Ok(0) => continue,
                Ok(n) => n,
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                    continue;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            };
            for &b in &buf[..n] {
                let Some(Ok(body)) = self.decoder.push(b) else {
                    continue;
                };
                let Ok(reply) = link::decode_reply(body) else {
                    continue;
                };
                match reply.id {
                    Some(got) if got == id => return Ok(Some(reply)),
                    None => return Ok(None),
                    Some(_) => {}
                }
            }
        }
        Err(TurntableError::Timeout { id, request: "reply", ms: wait.as_millis() as u64 })
    }

    fn done(&mut self, request: Request) -> Result<Status, TurntableError> {
        let what = name(&request);
        match self.request(request)? {
            Answer::Done(s) => Ok(s),
            _ => Err(TurntableError::Unexpected { request: what }),
        }
    }
}

impl<P: Read + Write> Turntable for LinkTurntable<P> {
    fn hello(&mut self) -> Result<ControllerInfo, TurntableError> {
        match self.request(Request::Hello { protocol: PROTOCOL_VERSION })? {
            Answer::Hello { protocol, firmware, board } => {
                Ok(ControllerInfo { protocol, firmware, board: board.as_str().to_string() })
            }
            _ => Err(TurntableError::Unexpected { request: "hello" }),
        }
    }

    fn status(&mut self) -> Result<Status, TurntableError> {
        self.done(Request::Status)
    }

    fn home(&mut self) -> Result<Status, TurntableError> {
        self.done(Request::Enable(true))?;
        self.done(Request::Home)
    }

    fn goto_deg(&mut self, deg: f64) -> Result<Status, TurntableError> {
        let angle_udeg = deg_to_udeg(deg)?;
        self.done(Request::Goto { angle_udeg })
    }

    fn config(&mut self) -> Result<StageConfig, TurntableError> {
        match self.request(Request::GetConfig)? {
            Answer::Config(c) => Ok(c),
            _ => Err(TurntableError::Unexpected { request: "get-config" }),
        }
    }
}
