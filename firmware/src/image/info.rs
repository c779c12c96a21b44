//! The text `fringe firmware info` prints for a parsed image (versions, flash table, splash
//! images with their compression and erase sectors, the default sequence and its LUT), and the
//! one-line summary of how splash data sits on erase sectors (`info` and `build`).

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec;
use core::fmt::Write as _;

use super::layout::{SECTOR_SIZE, TABLE_GROUPS};
use super::placement::sectors_spanned;
use super::{FlashImage, SectorUse, SeqEntry};

/// The `info` text of a parsed image.
pub fn describe(img: &FlashImage<'_>) -> String {
    let mut s = String::new();
    let bytes = img.bytes();
    let t = img.table();
    let _ = writeln!(s, "image: {} bytes (0x{:X})", bytes.len(), bytes.len());
    let _ = writeln!(
        s,
        "flash table @0x20000: version 0x{:X}, boot address 0x{:08X}, first free 0x{:08X}",
        t.version, t.boot_address, t.free_address
    );
    for (g, &(name, _, _)) in TABLE_GROUPS.iter().enumerate() {
        for (i, r) in t.group(g).iter().enumerate() {
            if !r.is_unused() {
                let _ = writeln!(s, "  {name}[{i}]: 0x{:08X}, {} bytes", r.address, r.size);
            }
        }
    }
    if let Err(e) = img.check_table() {
        let _ = writeln!(s, "  WARNING: {e} (flashing would be refused)");
    }
    let cfg = img.config();
    let (maj, min, sub) = cfg.version();
    let (off, size) = img.config_region();
    let _ = writeln!(
        s,
        "application config @0x{off:X} ({size} bytes, firmware {} layout, detected from the USB serial's place): version {maj}.{min}.{sub}, tag {:?}",
        cfg.layout().name(),
        String::from_utf8_lossy(cfg.firmware_tag())
    );
    let _ = writeln!(
        s,
        "  splash at startup {}, splash startup timeout {} ms",
        if cfg.splash_at_startup() { "on" } else { "off" },
        cfg.splash_startup_timeout_ms()
    );
    let led = cfg.led_currents();
    let _ = writeln!(
        s,
        "  LED currents (stored bytes; EVM: 255 − value = drive) R 0x{:02X} G 0x{:02X} B 0x{:02X}",
        led[0], led[1], led[2]
    );
    let sb = img.splash_block();
    let _ = writeln!(s, "splash block @0x{:X}: {} images", sb.offset, sb.count);
    let _ =
        writeln!(s, "  {:>3}  {:>9}  {:>9}  {:<11} size", "#", "offset", "bytes", "compression");
    let sector = SECTOR_SIZE as u64;
    for i in 0..sb.count {
        match img.blob(i) {
            Ok(Some(b)) => {
                let raw = b.header.width as usize * b.header.height as usize * 3;
                let (off, len) = (b.offset as u64, b.bytes.len() as u64);
                let span = sectors_spanned(off, len, sector);
                let first = off / sector * sector;
                let _ = writeln!(
                    s,
                    "  {:>3}  0x{:07X}  {:>9}  {:<11} {}x{} ({:.1}% of raw); {}{}",
                    i,
                    b.offset,
                    b.bytes.len(),
                    b.header.compression.name(),
                    b.header.width,
                    b.header.height,
                    100.0 * b.header.byte_count as f64 / raw as f64,
                    if span == 1 {
                        format!("sector 0x{first:X}")
                    } else {
                        format!("sectors 0x{first:X}..0x{:X}", first + (span - 1) * sector)
                    },
                    if span > len.div_ceil(sector) {
                        " (one more than its size needs)"
                    } else {
                        ""
                    }
                );
            }
            Ok(None) => {
                let _ = writeln!(s, "  {i:>3}  (unused slot)");
            }
            Err(e) => {
                let _ = writeln!(s, "  {i:>3}  error: {e}");
            }
        }
    }
    if let Ok(sz) = SECTOR_SIZE.try_into() {
        let _ = writeln!(s, "  {}", sector_summary(&img.sector_use(sz)));
    }
    if (sb.data_end as usize) < bytes.len() {
        let _ = writeln!(
            s,
            "  {} bytes after the last splash image (dropped when splash images change)",
            bytes.len() - sb.data_end as usize
        );
    }
    let mut il = [0u8; 256];
    let mut en = vec![SeqEntry::default(); 1824];
    match cfg.startup(&mut il, &mut en) {
        Ok(seq) => {
            let _ = writeln!(
                s,
                "default sequence: {} mode, autostart {}, source {}, trigger mode {}, exposure {} µs, period {} µs, {}, {} patterns to display",
                if seq.pattern_mode { "pattern" } else { "video" },
                if seq.autostart { "on" } else { "off" },
                match seq.source {
                    3 => "flash".to_string(),
                    0 => "video port".to_string(),
                    v => format!("{v}?"),
                },
                seq.trigger_mode,
                seq.exposure_us,
                seq.period_us,
                if seq.repeat { "repeat" } else { "once" },
                seq.num_patterns
            );
            let lut: Vec<String> = seq.image_lut.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(s, "  image LUT: {}", lut.join(" "));
            for (i, e) in seq.entries.iter().enumerate() {
                let [b0, b1, b2] = e.lut;
                let _ = write!(
                    s,
                    "  LUT {i:>3}: pattern {:>2}, {} bit, LEDs {}, trigger {}{}{}{}{}",
                    b0 >> 2,
                    b1 & 0x0F,
                    ["none", "R", "G", "RG", "B", "RB", "GB", "RGB"][((b1 >> 4) & 7) as usize],
                    ["internal", "ext+", "ext-", "continue"][(b0 & 3) as usize],
                    if b2 & 4 != 0 { ", buffer swap" } else { "" },
                    if b2 & 2 != 0 { ", black fill" } else { "" },
                    if b2 & 1 != 0 { ", inverted" } else { "" },
                    if b2 & 8 != 0 { ", TRIG_OUT_1 shared" } else { "" },
                );
                if matches!(seq.trigger_mode, 3 | 4) {
                    let _ = write!(s, ", {} / {} µs", e.exposure_us, e.period_us);
                }
                s.push('\n');
            }
        }
        Err(e) => {
            let _ = writeln!(s, "default sequence: {e}");
        }
    }
    s
}

/// One line on how the splash data sits on erase sectors (`info` and `build`).
pub fn sector_summary(u: &SectorUse) -> String {
    let mut s = format!(
        "sectors of {} KiB: splash block @0x{:X} {}",
        u.sector_size / 1024,
        u.block_offset,
        if u.block_aligned { "on a sector boundary" } else { "inside a sector" }
    );
    if u.padding_before_block > 0 {
        let _ = write!(s, " ({} bytes of 0xFF before it)", u.padding_before_block);
    }
    let _ = write!(
        s,
        "; {} bytes between images; {} of {} images span one sector more than their size needs",
        u.padding_between, u.extra_sector, u.images
    );
    if u.extra_sector > 0 {
        s += " (a change to one rewrites an extra sector)";
    }
    let _ = write!(
        s,
        "; splash data in {} sector{}, {} bytes free at the end of the last",
        u.sectors,
        if u.sectors == 1 { "" } else { "s" },
        u.free_in_last_sector
    );
    s
}
