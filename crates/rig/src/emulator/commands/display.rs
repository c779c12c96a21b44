//! Display family: display mode, video-port settings, test patterns, flash image load and
//! load timing, flips and the display area.

use fringe_firmware::sequence::loads::load_us_to_ticks;
use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;

use super::Outcome;
use crate::emulator::nack::Nack;
use crate::emulator::state::{AppState, Sequencer};
use crate::emulator::{Emulator, loads};

/// A display-family message, `None` for another family's.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Option<Outcome> {
    let code = msg.code();
    let images = emu.images_in_flash();
    let s = &mut emu.app;
    match msg {
        Message::LoadImage(v) => Some(load_image(s, code, *v, images)),
        Message::ImageLoadTiming(v) => Some(load_timing(s, code, *v, images)),
        Message::GetImageLoadTime(_) => Some(load_time(emu, code)),
        _ => register(s, msg).map(Ok),
    }
}

/// `0x1A39`: the image must be in flash.
fn load_image(s: &mut AppState, code: u16, v: LoadImage, images: u32) -> Outcome {
    if u32::from(v.index) >= images {
        return Err(Nack::ImageNotInFlash { code, index: u32::from(v.index), images });
    }
    s.loaded_image = v;
    Ok(None)
}

/// `0x1A3A` write: a non-empty range of images in flash.
fn load_timing(s: &mut AppState, code: u16, v: ImageLoadTiming, images: u32) -> Outcome {
    let (start, count) = (u32::from(v.start), u32::from(v.count));
    if count == 0 || start + count > images {
        return Err(Nack::ImageRangeNotInFlash { code, start, count, images });
    }
    s.image_load_timing = Some(v);
    Ok(None)
}

/// `0x1A3A` read: the requested images' total load time in the load model ([`loads`]).
fn load_time(emu: &Emulator, code: u16) -> Outcome {
    let t = emu.app.image_load_timing.ok_or(Nack::NoImageLoadTiming { code })?;
    let start = u32::from(t.start);
    let us: u64 = (start..start + u32::from(t.count))
        .map(|i| u64::from(loads::image_load_us(&emu.flash, i)))
        .sum();
    let ticks = load_us_to_ticks(u32::try_from(us).unwrap_or(u32::MAX));
    Ok(Some(ReplyData::GetImageLoadTime(ImageLoadTime(ticks))))
}

/// The family's plain registers: stored as written, read back as stored. `None` for a
/// message of another family.
fn register(s: &mut AppState, msg: &Message) -> Option<Option<ReplyData>> {
    let reply = match msg {
        Message::DisplayMode(m) => {
            if *m != s.display_mode {
                s.sequencer = Sequencer::Stopped;
                s.validation = None;
            }
            s.display_mode = *m;
            None
        }
        Message::InputSource(v) => {
            s.input_source = *v;
            None
        }
        Message::PixelFormat(v) => {
            s.pixel_format = *v;
            None
        }
        Message::PortClock(v) => {
            s.port_clock = *v;
            None
        }
        Message::DataChannelSwap(v) => {
            s.channel_swap = *v;
            None
        }
        Message::FpdMode(v) => {
            s.fpd_mode = *v;
            None
        }
        Message::TestPattern(v) => {
            s.test_pattern = *v;
            None
        }
        Message::TestPatternColor(v) => {
            s.test_pattern_color = *v;
            None
        }
        Message::LongAxisFlip(v) => {
            s.long_axis_flip = v.0;
            None
        }
        Message::ShortAxisFlip(v) => {
            s.short_axis_flip = v.0;
            None
        }
        Message::DisplayArea(v) => {
            s.display_area = *v;
            None
        }
        _ => return read(s, msg).map(Some),
    };
    Some(reply)
}

/// The family's register reads.
fn read(s: &AppState, msg: &Message) -> Option<ReplyData> {
    Some(match msg {
        Message::GetDisplayMode(_) => ReplyData::GetDisplayMode(s.display_mode),
        Message::GetInputSource(_) => ReplyData::GetInputSource(s.input_source),
        Message::GetPixelFormat(_) => ReplyData::GetPixelFormat(s.pixel_format),
        Message::GetPortClock(_) => ReplyData::GetPortClock(s.port_clock),
        Message::GetDataChannelSwap(_) => ReplyData::GetDataChannelSwap(s.channel_swap),
        Message::GetFpdMode(_) => ReplyData::GetFpdMode(s.fpd_mode),
        Message::GetTestPattern(_) => ReplyData::GetTestPattern(s.test_pattern),
        Message::GetTestPatternColor(_) => ReplyData::GetTestPatternColor(s.test_pattern_color),
        Message::GetLoadImage(_) => ReplyData::GetLoadImage(s.loaded_image),
        Message::GetLongAxisFlip(_) => ReplyData::GetLongAxisFlip(LongAxisFlip(s.long_axis_flip)),
        Message::GetShortAxisFlip(_) => {
            ReplyData::GetShortAxisFlip(ShortAxisFlip(s.short_axis_flip))
        }
        Message::GetDisplayArea(_) => ReplyData::GetDisplayArea(s.display_area),
        _ => return None,
    })
}
