//! Fuzzes one splash blob (header + data) through header parsing and decoding, and checks that
//! re-encoding a decoded image decodes to the same pixels.
#![no_main]

use fringe_firmware::image::{Composite, CompressionChoice, Place, SplashHeader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let place = Place::SplashBlob { index: 0, offset: 0 };
    let Ok(h) = SplashHeader::parse(data, place) else { return };
    if h.decoded_len() > 1 << 22 {
        return;
    }
    let body = &data[32..];
    if h.decode(body, None, place).is_err() {
        return;
    }
    let mut px = vec![0u8; h.decoded_len()];
    h.decode(body, Some(&mut px), place).expect("validated stream decodes");
    let c = Composite::from_brg(h.width, h.height, &px).expect("size matches");
    let (_, len) = c.resolve(CompressionChoice::Auto).expect("auto always resolves");
    let mut blob = vec![0u8; 32 + len];
    let (n, _) = c.encode_blob(CompressionChoice::Auto, &mut blob).expect("buffer sized");
    let h2 = SplashHeader::parse(&blob[..n], place).expect("own header parses");
    let mut px2 = vec![0u8; h2.decoded_len()];
    h2.decode(&blob[32..n], Some(&mut px2), place).expect("own stream decodes");
    assert_eq!(px, px2);
});
