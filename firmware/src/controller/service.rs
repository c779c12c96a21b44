//! The controller's request loop: bytes in, one reply frame out per frame received.

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{InputPin, OutputPin};
use fringe_protocol::link::{
    self, Answer, FrameDecoder, LinkError, PROTOCOL_VERSION, Reply, Request, Status, Version,
};

use super::stepper::Stepper;
use super::trigger::TriggerRouter;

/// This firmware's version (the crate's).
pub const FIRMWARE_VERSION: Version = Version {
    major: parse(env!("CARGO_PKG_VERSION_MAJOR")),
    minor: parse(env!("CARGO_PKG_VERSION_MINOR")),
    patch: parse(env!("CARGO_PKG_VERSION_PATCH")),
};

const fn parse(s: &str) -> u16 {
    let b = s.as_bytes();
    let mut i = 0;
    let mut v = 0u16;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as u16;
        i += 1;
    }
    v
}

/// A stage, its trigger router and the link decoder, answering requests.
#[derive(Debug)]
pub struct Controller<STEP, DIR, EN, HOME, D> {
    stepper: Stepper<STEP, DIR, EN, HOME, D>,
    triggers: TriggerRouter,
    decoder: FrameDecoder,
    board: &'static str,
    last: Option<Reply>,
}

impl<STEP, DIR, EN, HOME, D> Controller<STEP, DIR, EN, HOME, D>
where
    STEP: OutputPin,
    DIR: OutputPin,
    EN: OutputPin,
    HOME: InputPin,
    D: DelayNs,
{
    /// A controller named `board` (reported by hello) over `stepper`.
    pub fn new(stepper: Stepper<STEP, DIR, EN, HOME, D>, board: &'static str) -> Self {
        Self {
            stepper,
            triggers: TriggerRouter::new(),
            decoder: FrameDecoder::new(),
            board,
            last: None,
        }
    }

    /// The stage.
    pub fn stepper(&self) -> &Stepper<STEP, DIR, EN, HOME, D> {
        &self.stepper
    }

    /// The trigger router (for the board's trigger interrupt).
    pub fn triggers_mut(&mut self) -> &mut TriggerRouter {
        &mut self.triggers
    }

    /// Gives the stage back.
    pub fn release(self) -> Stepper<STEP, DIR, EN, HOME, D> {
        self.stepper
    }

    /// Takes received bytes; for every frame they complete, calls `send` with one encoded
    /// reply frame (a request's result, or the reason the frame was unusable).
    /// The host must give consecutive requests different ids.
    pub fn feed(&mut self, bytes: &[u8], mut send: impl FnMut(&[u8])) {
        let mut out = [0u8; link::MAX_ENCODED];
        for &b in bytes {
            let Some(frame) = self.decoder.push(b) else {
                continue;
            };
            let parsed = match frame {
                Ok(body) => link::decode_request(body),
                Err(e) => Err((None, e)),
            };
            let reply = match parsed {
                Ok((id, request)) => self.answer(id, request),
                Err((id, e)) => Reply { id, result: Err(e) },
            };
            // Every reply fits: the largest answer is well inside MAX_FRAME.
            if let Ok(n) = link::encode(&reply, &mut out) {
                send(&out[..n]);
            }
        }
    }

    /// The reply to request `id`. A request repeating the id just answered (the host sends
    /// again when it saw a damaged frame) gets the same reply without being carried out twice;
    /// a hello starts afresh.
    fn answer(&mut self, id: u16, request: Request) -> Reply {
        if let Some(last) = &self.last
            && last.id == Some(id)
            && !matches!(request, Request::Hello { .. })
        {
            return last.clone();
        }
        let reply = Reply { id: Some(id), result: self.handle(request) };
        self.last = Some(reply.clone());
        reply
    }

    /// Carries out one request.
    pub fn handle(&mut self, request: Request) -> Result<Answer, LinkError> {
        match request {
            Request::Hello { protocol } => {
                if protocol != PROTOCOL_VERSION {
                    return Err(LinkError::VersionMismatch {
                        host: protocol,
                        controller: PROTOCOL_VERSION,
                    });
                }
                let mut board = heapless::String::new();
                for c in self.board.chars() {
                    if board.push(c).is_err() {
                        break;
                    }
                }
                return Ok(Answer::Hello {
                    protocol: PROTOCOL_VERSION,
                    firmware: FIRMWARE_VERSION,
                    board,
                });
            }
            Request::Status => {}
            Request::Home => self.stepper.home()?,
            Request::Goto { angle_udeg } => self.stepper.goto_angle(angle_udeg)?,
            Request::Move { steps } => self.stepper.move_by(steps.into())?,
            Request::Enable(on) => self.stepper.set_enabled(on)?,
            Request::GetConfig => return Ok(Answer::Config(*self.stepper.config())),
            Request::SetConfig(cfg) => self.stepper.set_config(cfg)?,
            Request::Trigger(cfg) => self.triggers.configure(cfg)?,
            Request::ReadTriggers => {
                let (stamps_us, dropped) = self.triggers.take_stamps();
                return Ok(Answer::Triggers { count: self.triggers.count(), stamps_us, dropped });
            }
        }
        Ok(Answer::Done(self.status()))
    }

    /// The state now.
    pub fn status(&self) -> Status {
        Status {
            position_steps: self.stepper.position(),
            angle_udeg: self.stepper.angle_udeg(),
            steps_per_rev: self.stepper.steps_per_rev(),
            homed: self.stepper.is_homed(),
            enabled: self.stepper.is_enabled(),
            triggers: self.triggers.count(),
            camera_triggers: self.triggers.camera_count(),
        }
    }
}
