//! Message parsing never panics, and whatever decodes re-encodes to identical bytes:
//! arbitrary bytes are cut into OUT reports, reassembled, decoded as typed messages.
#![no_main]

use fringe_protocol::{Message, MessageAssembler};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut asm = MessageAssembler::new();
    for chunk in data.chunks(64) {
        if let Ok(Some(frame)) = asm.push(chunk) {
            if let Ok(msg) = Message::from_frame(&frame) {
                let again = msg.to_frame(frame.flags(), frame.seq()).expect("re-encode");
                assert_eq!(again.as_bytes(), frame.as_bytes(), "{msg:?}");
                let reports: Vec<_> = again.reports().collect();
                assert_eq!(reports.len(), frame.report_count());
                let _ = msg.parse_reply(frame.payload());
            }
        }
    }
    // Direct payload decoding with every code in the input's first bytes.
    if data.len() >= 3 {
        let code = u16::from_le_bytes([data[0], data[1]]);
        for dir in [fringe_protocol::Direction::Read, fringe_protocol::Direction::Write] {
            for c in [code, 0x1A00 | data[2] as u16, data[2] as u16] {
                if let Ok(m) = Message::decode(dir, c, &data[3..]) {
                    let mut buf = [0u8; 512];
                    let n = m.encode_payload(&mut buf).expect("encode");
                    assert_eq!(&buf[..n], &data[3..], "{m:?}");
                }
            }
        }
    }
});
