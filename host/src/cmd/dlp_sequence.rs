//! `fringe dlp sequence`: plan a pattern sequence, print it, validate it offline, send it in
//! the device's order (PROTOCOL.md §3.5), and with `--capture` write the composite images
//! (`fringe_rig::sequence`).

pub use fringe_rig::sequence::SequenceArgs as Cmd;

/// Runs `fringe dlp sequence`.
pub fn run(cmd: &Cmd) -> anyhow::Result<()> {
    let resolved = cmd.resolve()?;
    print!("{}", cmd.describe(&resolved)?);
    cmd.check_sendable(&resolved)?;
    if let Some(dir) = cmd.composites_dir() {
        for (stem, chunk) in cmd.write_composites(&resolved, &dir)? {
            println!("wrote {}.bmp and .png ({chunk} patterns)", stem.display());
        }
    }
    if cmd.plan_only {
        return Ok(());
    }
    let sent = cmd.send(&resolved.plan)?;
    if let Some(s) = sent.tightest {
        println!("image loads measured on the device (0x1A3A): tightest {s}");
    }
    let status = sent.status;
    println!(
        "device validation: status 0x{:02x}{}; sequence started",
        status.0,
        status.reasons().map(|r| format!(", {r}")).collect::<String>()
    );
    Ok(())
}
