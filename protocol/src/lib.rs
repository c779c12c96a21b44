//! `fringe-protocol`: the DLPC350 wire protocol (USB HID framing, every command as a typed
//! message with its exact byte encoding and I2C sub-address) and the host<->controller messages.
//!
//! `no_std`; encoding needs no allocation. See `SPEC.md` for what is stable.
#![cfg_attr(not(feature = "std"), no_std)]
