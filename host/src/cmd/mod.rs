//! One module per subcommand; each has a `Cmd` (clap args) and `Cmd::run`.

pub mod bench;
pub mod calibrate;
pub mod capture;
pub mod demo;
pub mod devices;
pub mod dlp;
pub mod dlp_sequence;
pub mod eval;
pub mod firmware;
pub mod patterns;
pub mod reconstruct;
pub mod report;
pub mod scan;
pub mod setup;
pub mod simulate;
pub mod studio;
pub mod turntable;
