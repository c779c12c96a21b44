//! Controller link framing: bytes restated by hand (postcard varints, COBS, bitwise CRC-32),
//! round trips of every message, and damaged frames reported, never panicking.

use fringe_protocol::link::{
    self, Answer, FrameDecoder, LinkError, Reply, Request, StageConfig, Status, TriggerConfig,
};
use rand::{Rng, SeedableRng};

/// IEEE CRC-32, bit by bit (reflected polynomial 0xEDB88320).
fn crc32_slow(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// COBS, written out: each zero replaced by the distance to the next one.
fn cobs_slow(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8];
    let mut code_at = 0;
    for &b in data {
        if b == 0 {
            out[code_at] = (out.len() - code_at) as u8;
            code_at = out.len();
            out.push(0);
        } else {
            out.push(b);
            if out.len() - code_at == 0xFF {
                out[code_at] = 0xFF;
                code_at = out.len();
                out.push(0);
            }
        }
    }
    out[code_at] = (out.len() - code_at) as u8;
    out
}

fn frame_slow(body: &[u8]) -> Vec<u8> {
    let mut raw = body.to_vec();
    raw.extend_from_slice(&crc32_slow(body).to_le_bytes());
    let mut out = vec![0];
    out.extend(cobs_slow(&raw));
    out.push(0);
    out
}

fn decode_all(bytes: &[u8]) -> Vec<Result<Vec<u8>, LinkError>> {
    let mut dec: FrameDecoder = FrameDecoder::new();
    bytes.iter().filter_map(|&b| dec.push(b).map(|r| r.map(|s| s.to_vec()))).collect()
}

#[test]
fn crc_reference_is_the_standard_one() {
    assert_eq!(crc32_slow(b"123456789"), 0xCBF4_3926);
}

#[test]
fn request_bytes_match_hand_encoding() {
    // (id = 300 → varint AC 02), Goto = variant 3, angle -1 → zigzag 1.
    let body = [0xAC, 0x02, 0x03, 0x01];
    let mut wire = [0u8; link::MAX_ENCODED];
    let n = link::encode_request(300, &Request::Goto { angle_udeg: -1 }, &mut wire).unwrap();
    assert_eq!(&wire[..n], frame_slow(&body).as_slice());
    // Hello{protocol: 1}: variant 0, then 1; Status: variant 1.
    let n = link::encode_request(1, &Request::Hello { protocol: 1 }, &mut wire).unwrap();
    assert_eq!(&wire[..n], frame_slow(&[0x01, 0x00, 0x01]).as_slice());
    let n = link::encode_request(0, &Request::Status, &mut wire).unwrap();
    assert_eq!(&wire[..n], frame_slow(&[0x00, 0x01]).as_slice());
}

fn all_requests() -> Vec<Request> {
    vec![
        Request::Hello { protocol: link::PROTOCOL_VERSION },
        Request::Status,
        Request::Home,
        Request::Goto { angle_udeg: i32::MIN },
        Request::Move { steps: i32::MAX },
        Request::Enable(false),
        Request::GetConfig,
        Request::SetConfig(StageConfig::DEFAULT),
        Request::Trigger(TriggerConfig { camera: true, divider: 3, width_us: 100 }),
        Request::ReadTriggers,
    ]
}

#[test]
fn every_request_round_trips() {
    let mut wire = [0u8; link::MAX_ENCODED];
    for (i, req) in all_requests().into_iter().enumerate() {
        let n = link::encode_request(i as u16, &req, &mut wire).unwrap();
        let frames = decode_all(&wire[..n]);
        assert_eq!(frames.len(), 1);
        let body = frames[0].clone().unwrap();
        assert_eq!(link::decode_request(&body), Ok((i as u16, req)));
    }
}

#[test]
fn every_answer_round_trips() {
    let status = Status {
        position_steps: -1 << 40,
        angle_udeg: 359_999_999,
        steps_per_rev: 12_800,
        homed: true,
        enabled: false,
        triggers: u32::MAX,
        camera_triggers: 7,
    };
    let answers = vec![
        Ok(Answer::Hello {
            protocol: 1,
            firmware: link::Version { major: 0, minor: 1, patch: 2 },
            board: heapless::String::try_from("simulator").unwrap(),
        }),
        Ok(Answer::Done(status)),
        Ok(Answer::Config(StageConfig::DEFAULT)),
        Ok(Answer::Triggers {
            count: 40,
            stamps_us: heapless::Vec::from_slice(&[u64::MAX; link::MAX_STAMPS]).unwrap(),
            dropped: 24,
        }),
        Err(LinkError::Stall { position: -5, expected: 12_800 }),
        Err(LinkError::OutOfRange { field: link::Field::Microsteps, value: 3, min: 1, max: 256 }),
    ];
    let mut wire = [0u8; link::MAX_ENCODED];
    for (i, result) in answers.into_iter().enumerate() {
        let reply = Reply { id: Some(i as u16), result };
        let n = link::encode(&reply, &mut wire).unwrap();
        let body = decode_all(&wire[..n]).remove(0).unwrap();
        assert_eq!(link::decode_reply(&body), Ok(reply));
    }
}

#[test]
fn damaged_frames_are_reported() {
    let mut wire = [0u8; link::MAX_ENCODED];
    let n = link::encode_request(5, &Request::Home, &mut wire).unwrap();
    // A flipped bit is a CRC error.
    let mut bad = wire[..n].to_vec();
    bad[3] ^= 0x10;
    assert_eq!(decode_all(&bad), vec![Err(LinkError::BadCrc)]);
    // Cut short (the rest lost, the next delimiter arrives): COBS or CRC complains.
    let mut cut = wire[..n - 3].to_vec();
    cut.push(0);
    let got = decode_all(&cut);
    assert_eq!(got.len(), 1);
    assert!(matches!(
        got[0],
        Err(LinkError::BadCrc | LinkError::BadFraming | LinkError::Truncated)
    ));
    // Too long for the buffer: reported once, and the next frame is intact.
    let mut long = vec![0x55u8; link::MAX_FRAME + 40];
    long.extend_from_slice(&wire[..n]);
    let got = decode_all(&long);
    assert_eq!(got[0], Err(LinkError::TooLong { max: link::MAX_FRAME as u16 }));
    assert_eq!(link::decode_request(got[1].as_ref().unwrap()), Ok((5, Request::Home)));
    // An intact frame with an unknown variant keeps its id.
    let n = link::encode(&(9u16, 200u8), &mut wire).unwrap();
    let body = decode_all(&wire[..n]).remove(0).unwrap();
    assert_eq!(link::decode_request(&body), Err((Some(9), LinkError::UnknownRequest)));
}

#[test]
fn random_bytes_never_panic_and_frames_after_them_survive() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    let mut wire = [0u8; link::MAX_ENCODED];
    let mut dec: FrameDecoder = FrameDecoder::new();
    for id in 0..2000u16 {
        let len = rng.random_range(0..300);
        for _ in 0..len {
            let b: u8 = rng.random();
            if let Some(Ok(body)) = dec.push(b) {
                let _ = link::decode_request(body);
                let _ = link::decode_reply(body);
            }
        }
        let n = link::encode_request(id, &Request::Move { steps: id as i32 }, &mut wire).unwrap();
        let mut got = None;
        for &b in &wire[..n] {
            if let Some(Ok(body)) = dec.push(b) {
                got = link::decode_request(body).ok();
            }
        }
        assert_eq!(got, Some((id, Request::Move { steps: id as i32 })));
    }
}
