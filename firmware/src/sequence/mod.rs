//! The pattern-sequence planner: from "these patterns, this depth, this exposure, this
//! trigger" to exactly what the DLPC350 needs, refusing what it would refuse.
//!
//! * [`depth`]: bit depths and the bit-plane map;
//! * [`composite`]: packing patterns into 24-bit images (and why four 8-bit ones do not fit);
//! * [`dither`]: 8-bit → lower-depth quantisation;
//! * [`timing`]: exposure/period rules, camera trigger sync;
//! * [`loads`]: image-load timing (which buffer swaps need a load, and whether it fits);
//! * [`plan`]: pattern LUT, image LUT, pattern config for a request ([`plan::plan`]);
//! * [`validate`]: offline validation mirroring the device's status bits;
//! * [`send`]: the messages in the device's order, validation poll and start.
//!
//! ```
//! use fringe_firmware::sequence::{BitDepth, plan, send, validate};
//!
//! // The paper's 3 frequencies × 4 steps as 8-bit patterns: 3 per image, 4 images.
//! let req = plan::PlanRequest { repeat: true, ..plan::PlanRequest::new(12, BitDepth::EIGHT, 50_000) };
//! let p: plan::SequencePlan = plan::plan(&req)?;
//! assert_eq!(p.images(), [0, 1, 2, 3]);
//! assert!(validate::validate(&p).is_clean());
//! // Too short for 8-bit: the device would set status bit 0; we know before sending.
//! let short: plan::SequencePlan = plan::plan(&plan::PlanRequest::new(12, BitDepth::EIGHT, 8000))?;
//! assert_eq!(validate::validate(&short).status.0, 0x01);
//! // The messages, in the order of PROTOCOL.md §3.5 (stop, display mode, source, …).
//! let mut codes = Vec::new();
//! send::setup_messages(&p, &send::SendOptions::ti(), |m| { codes.push(m.code()); Ok::<(), ()>(()) })
//!     .unwrap();
//! assert_eq!(codes[..6], [0x1A24, 0x1A1B, 0x1A22, 0x1A31, 0x1A23, 0x1A29]);
//! # Ok::<(), plan::PlanError>(())
//! ```

pub mod composite;
pub mod depth;
pub mod dither;
pub mod loads;
pub mod plan;
pub mod send;
pub mod timing;
pub mod validate;

pub use depth::BitDepth;
