//! `fringe-uf2 IN.elf OUT.uf2`: writes the loadable flash contents of an RP2040 ELF as UF2, the
//! format the Pico's BOOTSEL mass-storage bootloader takes.
//!
//! Written here rather than depending on elf2uf2-rs (a binary crate with a USB-copy front end
//! and its own dependency tree) because the conversion is ~100 lines: ELF32 program headers
//! → 256-byte flash pages → one 512-byte UF2 block per page.
#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::process::ExitCode;

const FLASH: std::ops::Range<u32> = 0x1000_0000..0x1100_0000;
const PAGE: u32 = 256;
const RP2040_FAMILY: u32 = 0xE48B_FF56;
const FLAG_FAMILY: u32 = 0x0000_2000;

fn u16_at(b: &[u8], o: usize) -> Result<u16, String> {
    b.get(o..o + 2)
        .map(|s| u16::from_le_bytes([s[0], s[1]]))
        .ok_or_else(|| format!("ELF truncated at {o}"))
}

fn u32_at(b: &[u8], o: usize) -> Result<u32, String> {
    b.get(o..o + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        .ok_or_else(|| format!("ELF truncated at {o}"))
}

/// Flash pages (address → 256 bytes) of the ELF's loadable segments, at their load addresses.
fn pages(elf: &[u8]) -> Result<BTreeMap<u32, [u8; PAGE as usize]>, String> {
    if elf.get(..4) != Some(b"\x7fELF") || elf.get(4) != Some(&1) || elf.get(5) != Some(&1) {
        return Err("not a 32-bit little-endian ELF file".into());
    }
    let (phoff, phsize, phnum) =
        (u32_at(elf, 0x1C)? as usize, u16_at(elf, 0x2A)? as usize, u16_at(elf, 0x2C)?);
    let mut out = BTreeMap::new();
    for i in 0..phnum as usize {
        let h = phoff + i * phsize;
        let (kind, offset, paddr, filesz) =
            (u32_at(elf, h)?, u32_at(elf, h + 4)?, u32_at(elf, h + 12)?, u32_at(elf, h + 16)?);
        if kind != 1 || filesz == 0 {
            continue;
        }
        if !FLASH.contains(&paddr) || !FLASH.contains(&(paddr + filesz - 1)) {
            return Err(format!("segment at {paddr:#010x} (+{filesz}) is outside flash"));
        }
        let data = elf
            .get(offset as usize..(offset + filesz) as usize)
            .ok_or_else(|| format!("segment data at {offset} past the end of the file"))?;
        for (k, &byte) in data.iter().enumerate() {
            let addr = paddr + k as u32;
            let page = out.entry(addr & !(PAGE - 1)).or_insert([0u8; PAGE as usize]);
            page[(addr % PAGE) as usize] = byte;
        }
    }
    if out.is_empty() {
        return Err("no loadable segment in flash".into());
    }
    Ok(out)
}

/// One 512-byte UF2 block per page.
fn uf2(pages: &BTreeMap<u32, [u8; PAGE as usize]>) -> Vec<u8> {
    let total = pages.len() as u32;
    let mut out = Vec::with_capacity(pages.len() * 512);
    for (n, (addr, data)) in pages.iter().enumerate() {
        for word in
            [0x0A32_4655, 0x9E5D_5157, FLAG_FAMILY, *addr, PAGE, n as u32, total, RP2040_FAMILY]
        {
            out.extend_from_slice(&u32::to_le_bytes(word));
        }
        out.extend_from_slice(data);
        out.extend_from_slice(&[0u8; 476 - PAGE as usize]);
        out.extend_from_slice(&0x0AB1_6F30u32.to_le_bytes());
    }
    out
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let [_, input, output] = args.as_slice() else {
        eprintln!("usage: fringe-uf2 IN.elf OUT.uf2");
        return ExitCode::from(2);
    };
    let run = || -> Result<usize, String> {
        let elf = std::fs::read(input).map_err(|e| format!("{input}: {e}"))?;
        let pages = pages(&elf)?;
        std::fs::write(output, uf2(&pages)).map_err(|e| format!("{output}: {e}"))?;
        Ok(pages.len())
    };
    match run() {
        Ok(n) => {
            println!("{output}: {n} blocks ({} KiB of flash)", n / 4);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made ELF: one PT_LOAD of 300 bytes at 0x10000080.
    fn elf() -> Vec<u8> {
        let mut e = vec![0u8; 0x34 + 32];
        e[..6].copy_from_slice(b"\x7fELF\x01\x01");
        e[0x1C..0x20].copy_from_slice(&0x34u32.to_le_bytes());
        e[0x2A..0x2C].copy_from_slice(&32u16.to_le_bytes());
        e[0x2C..0x2E].copy_from_slice(&1u16.to_le_bytes());
        let off = e.len() as u32;
        for (i, v) in [1u32, off, 0x1000_0080, 0x1000_0080, 300, 300].iter().enumerate() {
            e[0x34 + 4 * i..0x38 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        e.extend((0..300).map(|i| (i % 251) as u8 + 1));
        e
    }

    #[test]
    fn segment_lands_in_the_right_pages_and_blocks() {
        let p = pages(&elf()).unwrap();
        assert_eq!(p.keys().copied().collect::<Vec<_>>(), [0x1000_0000, 0x1000_0100]);
        assert_eq!(p[&0x1000_0000][0x7F], 0);
        assert_eq!(p[&0x1000_0000][0x80], 1);
        assert_eq!(p[&0x1000_0100][299 - 0x80], (299 % 251) as u8 + 1);
        let u = uf2(&p);
        assert_eq!(u.len(), 1024);
        assert_eq!(&u[..4], &[0x55, 0x46, 0x32, 0x0A]); // "UF2\n"
        assert_eq!(u32_at(&u, 512 + 12).unwrap(), 0x1000_0100);
        assert_eq!(u32_at(&u, 512 + 20).unwrap(), 1);
        assert_eq!(u32_at(&u, 512 + 24).unwrap(), 2);
        assert_eq!(u32_at(&u, 28).unwrap(), RP2040_FAMILY);
        assert_eq!(u32_at(&u, 508).unwrap(), 0x0AB1_6F30);
    }

    #[test]
    fn non_elf_and_out_of_flash_are_refused() {
        assert!(pages(b"hello").is_err());
        let mut e = elf();
        e[0x34 + 12..0x34 + 16].copy_from_slice(&0x2000_0000u32.to_le_bytes());
        assert!(pages(&e).unwrap_err().contains("outside flash"));
    }
}
