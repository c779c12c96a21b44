//! Fuzzes the whole-image parser: arbitrary bytes are placed after a valid synthetic prefix
//! (so the fuzzer reaches the splash block and blobs quickly) and also parsed alone.
#![no_main]

use std::sync::OnceLock;

use fringe_firmware::image::synthetic::{SyntheticOptions, base_image};
use fringe_firmware::image::{FlashImage, ImageBuilder};
use libfuzzer_sys::fuzz_target;

fn base() -> &'static [u8] {
    static BASE: OnceLock<Vec<u8>> = OnceLock::new();
    BASE.get_or_init(|| base_image(&SyntheticOptions { app_code_len: 16, tag: b"fuzz", ..Default::default() }))
}

fuzz_target!(|data: &[u8]| {
    let _ = FlashImage::parse(data);
    // Mutate the splash block and after: keep the prefix up to the splash table.
    let b = base();
    let splash = b.len() - 12;
    let mut img = b[..splash].to_vec();
    img.extend_from_slice(data);
    if let Ok(p) = FlashImage::parse(&img) {
        let _ = p.check_table();
        let mut out = Vec::new();
        for blob in p.blobs() {
            out.resize(blob.header.decoded_len().min(1 << 24), 0);
            let _ = blob.decode_into(&mut out);
        }
        let rebuilt = ImageBuilder::from_image(&p).build().expect("unchanged build");
        assert_eq!(rebuilt, img, "parse → build must be identity");
    }
});
