//! `fringe setup udev`: install the udev rules that give the projector, USB3 Vision cameras
//! and the turntable controller to non-root users. Without root it prints what it would do.

use std::path::Path;

use anyhow::Context;

/// The rules file shipped in `udev/`.
const RULES: &str = include_str!("../../../udev/70-fringe.rules");
/// Where the rules go.
const TARGET: &str = "/etc/udev/rules.d/70-fringe.rules";

/// Arguments of `fringe setup`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Install udev rules (root), or print them and the commands (otherwise).
    Udev {
        /// Only print, even as root.
        #[arg(long)]
        dry_run: bool,
    },
}

fn is_root() -> bool {
    #[cfg(unix)]
    // SAFETY: geteuid has no preconditions.
    unsafe {
        libc::geteuid() == 0
    }
    #[cfg(not(unix))]
    false
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let What::Udev { dry_run } = self.what;
        if dry_run || !is_root() {
            println!(
                "# not root: nothing installed. As root, `fringe setup udev` would write {TARGET}:"
            );
            println!("{RULES}");
            println!("# then run: udevadm control --reload-rules && udevadm trigger");
            println!("# and add yourself to the plugdev group: usermod -aG plugdev $USER");
            return Ok(());
        }
        fringe_recon::io::atomic_write(Path::new(TARGET), RULES.as_bytes())
            .with_context(|| format!("writing {TARGET}"))?;
        for args in [&["control", "--reload-rules"][..], &["trigger"][..]] {
            let status = std::process::Command::new("udevadm").args(args).status();
            match status {
                Ok(s) if s.success() => {}
                Ok(s) => println!("warning: udevadm {} exited with {s}", args.join(" ")),
                Err(e) => {
                    println!("warning: udevadm {}: {e} (reload udev by hand)", args.join(" "))
                }
            }
        }
        println!("installed {TARGET}; replug the devices");
        Ok(())
    }
}
