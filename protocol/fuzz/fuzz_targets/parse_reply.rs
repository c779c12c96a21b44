//! Reply parsing never panics: arbitrary bytes are cut into IN reports and fed to the reply
//! assembler; complete replies are checked and decoded as the reply of every read request.
#![no_main]

use fringe_protocol::frame::{ReplyAssembler, parse_reply};
use fringe_protocol::{Direction, Message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = parse_reply(&data[..data.len().min(64)]);
    let mut asm = ReplyAssembler::new();
    for chunk in data.chunks(64) {
        if let Ok(Some(reply)) = asm.push(chunk) {
            let _ = reply.check(true);
            let bytes = reply.data();
            // Interpret the data as the reply of each read command code seen in the input.
            let code =
                u16::from_le_bytes([*data.first().unwrap_or(&0), *data.get(1).unwrap_or(&0x1A)]);
            for c in [code, 0x1A34, 0x0015, 0x1AFF, 0x0205, 0x1A1A, 0x0B01, 0x1A3E] {
                if let Ok(req) = Message::decode(Direction::Read, c, &[]) {
                    let _ = req.parse_reply(bytes);
                }
                if let Ok(req) = Message::decode(Direction::Read, c, &bytes[..bytes.len().min(1)]) {
                    let _ = req.parse_reply(bytes);
                }
            }
        }
    }
});
