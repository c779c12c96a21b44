//! `fringe devices`: list connected projectors, cameras and serial ports, and print the
//! `[devices]` lines of `rig.toml` selecting them. Never panics without USB.

use fringe_rig::devices::{list_projectors, list_serial_ports};

/// Arguments of `fringe devices`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        println!("Projectors (DLPC350, USB HID 0451:6401):");
        let mut config = Vec::new();
        match list_projectors() {
            Ok(found) if found.is_empty() => println!("  none found"),
            Ok(found) => {
                for f in found {
                    println!("  {}", f.description);
                    config.push(f.config);
                }
            }
            Err(e) => println!("  {e}"),
        }
        println!("Cameras (USB3 Vision):");
        match fringe_rig::devices::list_cameras() {
            Ok(found) if found.is_empty() => println!("  none found"),
            Ok(found) => {
                for f in found {
                    println!("  {}", f.description);
                    config.push(f.config);
                }
            }
            Err(e) => println!("  {e}"),
        }
        println!("Serial ports (turntable controller):");
        let ports = list_serial_ports();
        if ports.is_empty() {
            println!("  none found");
        }
        for f in ports {
            println!("  {}", f.description);
            config.push(f.config);
        }
        println!(
            "\n# [devices] lines for rig.toml (the virtual rig: projector = \"emulator\", camera backend = \"sim\"):"
        );
        if config.is_empty() {
            println!("[devices]\nprojector = \"emulator\"\n\n[devices.camera]\nbackend = \"sim\"");
        } else {
            for c in config {
                println!("{c}");
            }
        }
        Ok(())
    }
}
