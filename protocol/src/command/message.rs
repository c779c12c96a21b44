//! [`Message`]: any DLPC350 message as one enum (for analysers, emulators and generic
//! senders), and [`ReplyData`]: the decoded reply of any read.

use super::bootloader::*;
use super::display::*;
use super::led::*;
use super::pattern::*;
use super::system::*;
use super::varexp::*;
use super::{Command, Get, Payload, Read};
use crate::error::{Error, Result};
use crate::frame::{Direction, Frame};

macro_rules! messages {
    (writes { $($w:ident,)* } reads { $($r:ident ( $rt:ty ),)* }) => {
        /// Any DLPC350 message, typed. Variants are named after the command types; read
        /// requests are the `Get…` variants (plus [`MemoryRead`] and [`BootloaderInfo`]).
        #[derive(Debug, Clone, PartialEq, Eq)]
        #[allow(clippy::large_enum_variant)]
        pub enum Message {
            $(
                #[doc = concat!("Write: [`", stringify!($w), "`].")]
                $w($w),
            )*
            $(
                #[doc = concat!("Read request `", stringify!($rt), "`.")]
                $r($rt),
            )*
        }

        /// The decoded reply data of a read, one variant per read variant of [`Message`].
        #[derive(Debug, Clone, PartialEq, Eq)]
        #[allow(clippy::large_enum_variant)]
        pub enum ReplyData {
            $(
                #[doc = concat!("Reply to `", stringify!($rt), "`.")]
                $r(<$rt as Read>::Reply),
            )*
        }

        impl Message {
            /// Decodes a message from its direction (flags bit 7), command code and payload.
            /// Unknown codes and malformed or out-of-range payloads are errors.
            pub fn decode(direction: Direction, code: u16, payload: &[u8]) -> Result<Self> {
                match direction {
                    Direction::Write => {
                        $(if code == <$w as Command>::CODE {
                            return <$w as Payload>::decode(payload).map(Message::$w);
                        })*
                    }
                    Direction::Read => {
                        $(if code == <$rt as Command>::CODE {
                            return <$rt as Payload>::decode(payload).map(Message::$r);
                        })*
                    }
                }
                Err(Error::UnknownCommand { code, direction: direction.as_str() })
            }

            /// The 16-bit command code.
            pub fn code(&self) -> u16 {
                match self {
                    $(Message::$w(_) => <$w as Command>::CODE,)*
                    $(Message::$r(_) => <$rt as Command>::CODE,)*
                }
            }

            /// The I2C sub-address, if any.
            pub fn i2c(&self) -> Option<u8> {
                match self {
                    $(Message::$w(_) => <$w as Command>::I2C,)*
                    $(Message::$r(_) => <$rt as Command>::I2C,)*
                }
            }

            /// Name as in the fact sheet.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Message::$w(_) => <$w as Command>::NAME,)*
                    $(Message::$r(_) => <$rt as Command>::NAME,)*
                }
            }

            /// Read or write.
            pub fn direction(&self) -> Direction {
                match self {
                    $(Message::$w(_) => <$w as Command>::DIRECTION,)*
                    $(Message::$r(_) => <$rt as Command>::DIRECTION,)*
                }
            }

            /// Whether TI's code requests an ACK / reply (see [`Command::ACK`]).
            pub fn ack(&self) -> bool {
                match self {
                    $(Message::$w(_) => <$w as Command>::ACK,)*
                    $(Message::$r(_) => true,)*
                }
            }

            /// Encodes the payload into `out`.
            pub fn encode_payload(&self, out: &mut [u8]) -> Result<usize> {
                match self {
                    $(Message::$w(m) => m.encode(out),)*
                    $(Message::$r(m) => m.encode(out),)*
                }
            }

            /// Decodes reply data for this message strictly ([`Payload::decode`]: exact
            /// length, reserved bits named): `None` for writes. For analysers.
            pub fn parse_reply(&self, data: &[u8]) -> Result<Option<ReplyData>> {
                match self {
                    $(Message::$w(_) => Ok(None),)*
                    $(Message::$r(_) => <<$rt as Read>::Reply as Payload>::decode(data)
                        .map(|d| Some(ReplyData::$r(d))),)*
                }
            }

            /// Decodes a device's reply data as TI's code does ([`Payload::decode_reply`]:
            /// longer data accepted, reserved bits masked): `None` for writes.
            pub fn parse_device_reply(&self, data: &[u8]) -> Result<Option<ReplyData>> {
                match self {
                    $(Message::$w(_) => Ok(None),)*
                    $(Message::$r(_) => <<$rt as Read>::Reply as Payload>::decode_reply(data)
                        .map(|d| Some(ReplyData::$r(d))),)*
                }
            }
        }

        impl ReplyData {
            /// Encodes the reply data (as a device would send it) into `out`.
            pub fn encode(&self, out: &mut [u8]) -> Result<usize> {
                match self {
                    $(ReplyData::$r(d) => d.encode(out),)*
                }
            }
        }

        $(impl From<$w> for Message {
            fn from(m: $w) -> Self {
                Message::$w(m)
            }
        })*
        $(impl From<$rt> for Message {
            fn from(m: $rt) -> Self {
                Message::$r(m)
            }
        })*
    };
}

messages! {
    writes {
        PowerControl, SoftwareReset, MemoryWrite, BufferFreeze, DmdPark, GammaCorrection,
        DisplayMode, InputSource, PixelFormat, PortClock, DataChannelSwap, FpdMode, TestPattern,
        TestPatternColor, LoadImage, ImageLoadTiming, LongAxisFlip, ShortAxisFlip, DisplayArea,
        LedEnable, LedCurrent, LedPwmPolarity, RedStrobeDelay, GreenStrobeDelay, BlueStrobeDelay,
        PatternDisplay, PatternSource, TriggerMode, ExposurePeriod, PatternConfig, MailboxAddress,
        MailboxControl, MailboxData, ValidateSequence, InvertData, TrigOut1, TrigOut2,
        TrigIn1Delay, TrigIn2Polarity,
        VarExpLutData, VarExpLutOffset, VarExpConfig,
        EnterProgrammingMode, SetFlashType, SetFlashAddress, SectorErase, SetDownloadSize,
        DownloadData, ComputeChecksum, ExitProgrammingMode, BlSplMode,
    }
    reads {
        GetPowerControl(Get<PowerControl>),
        GetHardwareStatus(GetHardwareStatus),
        GetSystemStatus(GetSystemStatus),
        GetMainStatus(GetMainStatus),
        GetVersion(GetVersion),
        GetFirmwareTag(GetFirmwareTag),
        GetImageCount(GetImageCount),
        MemoryRead(MemoryRead),
        GetVideoSignalStatus(GetVideoSignalStatus),
        GetDisplayMode(Get<DisplayMode>),
        GetInputSource(Get<InputSource>),
        GetPixelFormat(Get<PixelFormat>),
        GetPortClock(Get<PortClock>),
        GetDataChannelSwap(Get<DataChannelSwap>),
        GetFpdMode(Get<FpdMode>),
        GetTestPattern(Get<TestPattern>),
        GetTestPatternColor(Get<TestPatternColor>),
        GetLoadImage(Get<LoadImage>),
        GetImageLoadTime(GetImageLoadTime),
        GetLongAxisFlip(Get<LongAxisFlip>),
        GetShortAxisFlip(Get<ShortAxisFlip>),
        GetDisplayArea(Get<DisplayArea>),
        GetLedEnable(Get<LedEnable>),
        GetLedCurrent(Get<LedCurrent>),
        GetLedPwmPolarity(Get<LedPwmPolarity>),
        GetRedStrobeDelay(Get<RedStrobeDelay>),
        GetGreenStrobeDelay(Get<GreenStrobeDelay>),
        GetBlueStrobeDelay(Get<BlueStrobeDelay>),
        GetPatternDisplay(Get<PatternDisplay>),
        GetPatternSource(Get<PatternSource>),
        GetTriggerMode(Get<TriggerMode>),
        GetExposurePeriod(Get<ExposurePeriod>),
        GetPatternConfig(Get<PatternConfig>),
        GetMailboxData(Get<MailboxData>),
        GetValidationStatus(GetValidationStatus),
        GetTrigOut1(Get<TrigOut1>),
        GetTrigOut2(Get<TrigOut2>),
        GetTrigIn1Delay(Get<TrigIn1Delay>),
        GetTrigIn2Polarity(Get<TrigIn2Polarity>),
        GetVarExpLutData(Get<VarExpLutData>),
        GetVarExpConfig(Get<VarExpConfig>),
        BootloaderInfo(BootloaderInfo),
        GetBootloaderStatus(GetBootloaderStatus),
    }
}

impl Message {
    /// Decodes a complete frame (direction from its flags).
    pub fn from_frame(frame: &Frame) -> Result<Self> {
        Self::decode(frame.flags().direction(), frame.code(), frame.payload())
    }

    /// Builds the frame of this message with explicit flags and sequence byte.
    pub fn to_frame(&self, flags: crate::frame::Flags, seq: u8) -> Result<Frame> {
        Frame::with_payload(flags, seq, self.code(), |out| self.encode_payload(out))
    }
}
