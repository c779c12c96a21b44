//! A transport that replays a transcript: every OUT report must equal the recorded one
//! (`canonical_hex`), every read gets the recorded IN report; the first difference fails.

use fringe_protocol::{REPORT_LEN, Transport};

use crate::error::TransportError;
use crate::transcript::{Record, report_from_hex, to_hex};

enum Step {
    Out([u8; REPORT_LEN], usize),
    In([u8; REPORT_LEN]),
}

/// Replays the `out`/`in` records of a transcript in order.
pub struct Replay {
    steps: Vec<(usize, Step)>,
    pos: usize,
    /// Compare only the `valid_bytes` of each OUT report instead of all 64 canonical bytes.
    pub valid_bytes_only: bool,
}

impl std::fmt::Debug for Replay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Replay {{ step {} of {} }}", self.pos, self.steps.len())
    }
}

impl Replay {
    /// From parsed records (other record types are skipped).
    pub fn new(records: &[Record]) -> Result<Self, TransportError> {
        let mut steps = Vec::new();
        for (i, r) in records.iter().enumerate() {
            match r {
                Record::Out(o) => {
                    steps.push((i, Step::Out(report_from_hex(&o.canonical_hex)?, o.valid_bytes)))
                }
                Record::In(x) => steps.push((i, Step::In(report_from_hex(&x.hex)?))),
                _ => {}
            }
        }
        Ok(Replay { steps, pos: 0, valid_bytes_only: false })
    }

    /// From a transcript file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, TransportError> {
        Self::new(&crate::transcript::read_file(path)?)
    }

    /// Ok when every recorded report was consumed.
    pub fn finish(&self) -> Result<(), TransportError> {
        match self.steps.get(self.pos) {
            None => Ok(()),
            Some((i, s)) => Err(TransportError::ReplayMismatch {
                index: *i,
                message: format!(
                    "session ended with {} recorded reports left (next: {})",
                    self.steps.len() - self.pos,
                    match s {
                        Step::Out(..) => "OUT",
                        Step::In(_) => "IN",
                    }
                ),
            }),
        }
    }

    /// Recorded reports not yet consumed.
    pub fn remaining(&self) -> usize {
        self.steps.len() - self.pos
    }
}

impl Transport for Replay {
    type Error = TransportError;

    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        match self.steps.get(self.pos) {
            Some((i, Step::Out(expected, valid))) => {
                let n = if self.valid_bytes_only { *valid } else { REPORT_LEN };
                if report[..n] != expected[..n] {
                    return Err(TransportError::ReplayMismatch {
                        index: *i,
                        message: format!(
                            "OUT differs\n  expected {}\n  got      {}",
                            to_hex(&expected[..n]),
                            to_hex(&report[..n])
                        ),
                    });
                }
                self.pos += 1;
                Ok(())
            }
            Some((i, Step::In(_))) => Err(TransportError::ReplayMismatch {
                index: *i,
                message: format!("OUT {} where the recording reads a reply", to_hex(report)),
            }),
            None => Err(TransportError::ReplayMismatch {
                index: usize::MAX,
                message: format!("OUT {} after the end of the recording", to_hex(report)),
            }),
        }
    }

    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        _timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        match self.steps.get(self.pos) {
            Some((_, Step::In(r))) => {
                *report = *r;
                self.pos += 1;
                Ok(true)
            }
            Some((i, Step::Out(..))) => Err(TransportError::ReplayMismatch {
                index: *i,
                message: "read where the recording sends the next message".into(),
            }),
            None => Err(TransportError::ReplayMismatch {
                index: usize::MAX,
                message: "read after the end of the recording".into(),
            }),
        }
    }
}
