//! LED family: enable, current, PWM polarity and strobe delays; all registers the device
//! accepts as they come (range checks are the decoder's).

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;

use super::Outcome;
use crate::emulator::state::AppState;

/// An LED-family message, `None` for another family's.
pub(super) fn handle(s: &mut AppState, msg: &Message) -> Option<Outcome> {
    let reply = match msg {
        Message::LedEnable(v) => {
            s.led_enable = *v;
            None
        }
        Message::LedCurrent(v) => {
            s.led_current = *v;
            None
        }
        Message::LedPwmPolarity(v) => {
            s.led_polarity = *v;
            None
        }
        Message::RedStrobeDelay(v) => {
            s.strobe[0] = v.0;
            None
        }
        Message::GreenStrobeDelay(v) => {
            s.strobe[1] = v.0;
            None
        }
        Message::BlueStrobeDelay(v) => {
            s.strobe[2] = v.0;
            None
        }
        Message::GetLedEnable(_) => Some(ReplyData::GetLedEnable(s.led_enable)),
        Message::GetLedCurrent(_) => Some(ReplyData::GetLedCurrent(s.led_current)),
        Message::GetLedPwmPolarity(_) => Some(ReplyData::GetLedPwmPolarity(s.led_polarity)),
        Message::GetRedStrobeDelay(_) => {
            Some(ReplyData::GetRedStrobeDelay(RedStrobeDelay(s.strobe[0])))
        }
        Message::GetGreenStrobeDelay(_) => {
            Some(ReplyData::GetGreenStrobeDelay(GreenStrobeDelay(s.strobe[1])))
        }
        Message::GetBlueStrobeDelay(_) => {
            Some(ReplyData::GetBlueStrobeDelay(BlueStrobeDelay(s.strobe[2])))
        }
        _ => return None,
    };
    Some(Ok(reply))
}
