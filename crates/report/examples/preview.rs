//! Writes the synthetic example capture and OUT folder into DIR and its report:
//! `cargo run -p fringe-report --example preview -- DIR [--ftp]`, then open DIR/out/report.html.

use std::path::PathBuf;

use fringe_report::example::{ExampleOptions, write_example};
use fringe_report::{ReportOptions, build};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().ok_or("usage: preview DIR [--ftp]")?);
    let ftp = args.any(|a| a == "--ftp");
    let out = write_example(&dir, &ExampleOptions { ftp, ..Default::default() })?;
    let s = build(&out, &ReportOptions::default())?;
    println!("{} ({} bytes, {} PNGs)", s.html.display(), s.html_bytes, s.pngs.len());
    for n in s.notes {
        println!("note: {n}");
    }
    Ok(())
}
