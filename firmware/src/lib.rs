//! `fringe-firmware`: the DLP4500 pattern-sequence planner (24-bit composites, LUTs,
//! exposure/period rules, trigger sync, offline validation) and the firmware-image format.
//!
//! `no_std`, no USB; works on caller-supplied buffers.

#![forbid(unsafe_code)]
#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "alloc")]
extern crate alloc;

#[cfg(feature = "folder")]
pub mod build;
pub mod controller;
#[cfg(feature = "folder")]
pub mod folder;
pub mod i2c;
pub mod image;
#[cfg(feature = "folder")]
pub mod inspect;
pub mod sequence;
