//! Variable-exposure family: the var-exp LUT configuration, offset and entries (each with its
//! own exposure and period), under the same stopped-sequencer rule as the pattern family.

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::lut::MAX_VAR_EXP_LUT_ENTRIES;
use fringe_protocol::prelude::*;

use super::{Outcome, configure};
use crate::emulator::Emulator;
use crate::emulator::nack::Nack;
use crate::emulator::state::AppState;

/// A var-exp-family message, `None` for another family's.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Option<Outcome> {
    let code = msg.code();
    let s = &emu.app;
    Some(match msg {
        Message::VarExpConfig(v) => configure(emu, code, |s| s.var_exp_config = *v),
        Message::VarExpLutOffset(v) => configure(emu, code, |s| {
            s.var_exp_offset = v.index() as usize;
            s.mailbox_offset = v.index() as usize;
        }),
        Message::VarExpLutData(d) => configure(emu, code, |s| write_entry(s, *d)),
        Message::GetVarExpConfig(_) => Ok(Some(ReplyData::GetVarExpConfig(s.var_exp_config))),
        Message::GetVarExpLutData(_) => {
            let index = s.var_exp_offset;
            match s.var_exp_lut.get(index).copied().flatten() {
                Some(d) => Ok(Some(ReplyData::GetVarExpLutData(d))),
                None => Err(Nack::VarExpEntryNotWritten { code, index }),
            }
        }
        _ => return None,
    })
}

/// `0x1A3E`: stores the entry at the var-exp offset, which advances (up to the last entry).
fn write_entry(s: &mut AppState, d: VarExpLutData) {
    let i = s.var_exp_offset;
    if s.var_exp_lut.len() <= i {
        s.var_exp_lut.resize(i + 1, None);
    }
    s.var_exp_lut[i] = Some(d);
    if i + 1 < MAX_VAR_EXP_LUT_ENTRIES {
        s.var_exp_offset = i + 1;
    }
}
