//! LED enable, current (PWM), polarity and strobe delays (PROTOCOL.md §2.3).

use super::{Fixed, Register, byte_enum, fixed_command};
use crate::error::{Error, Result};

/// LED enable `0x1A07` (I2C 0x10): b0 red, b1 green, b2 blue, b3 sequencer controls the LEDs
/// (then b0–b2 are ignored). Bits 7:4 reserved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct LedEnable {
    /// b3: the pattern sequencer switches the LEDs.
    pub sequencer: bool,
    /// b0: red on (manual mode).
    pub red: bool,
    /// b1: green on (manual mode).
    pub green: bool,
    /// b2: blue on (manual mode).
    pub blue: bool,
}
impl LedEnable {
    /// LEDs switched by the sequencer.
    pub const SEQUENCER: Self =
        LedEnable { sequencer: true, red: false, green: false, blue: false };
}
impl Fixed<1> for LedEnable {
    const RESERVED: [u8; 1] = [0xF0];
    fn to_array(&self) -> [u8; 1] {
        [self.red as u8
            | (self.green as u8) << 1
            | (self.blue as u8) << 2
            | (self.sequencer as u8) << 3]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        if b[0] & 0xF0 != 0 {
            return Err(Error::InvalidValue { field: "LedEnable", value: b[0] as u32 });
        }
        Ok(LedEnable {
            red: b[0] & 1 != 0,
            green: b[0] & 2 != 0,
            blue: b[0] & 4 != 0,
            sequencer: b[0] & 8 != 0,
        })
    }
}
fixed_command!(LedEnable, 1, 0x1A07, Some(0x10), "LED enable", Write);
impl Register for LedEnable {}

/// LED current (PWM) `0x0B01` (I2C 0x4B): red, green, blue, 0…255 each — the raw bytes.
///
/// **EVM polarity:** on the LightCrafter 4500 EVM a *bigger* byte gives *less* light; TI's SDK
/// (S2) and QDSpy (S6) write `255 − value`. This type holds the bytes as sent; use
/// [`LedCurrent::from_brightness`] / [`LedCurrent::brightness`] for the inverted view.
/// Firmware defaults are 0x97, 0x78, 0x7D (104/135/130 after inversion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct LedCurrent {
    /// Red PWM byte as sent.
    pub red: u8,
    /// Green PWM byte as sent.
    pub green: u8,
    /// Blue PWM byte as sent.
    pub blue: u8,
}
impl LedCurrent {
    /// From brightness values (255 = most light on the EVM): sends `255 − value`.
    pub const fn from_brightness(red: u8, green: u8, blue: u8) -> Self {
        LedCurrent { red: 255 - red, green: 255 - green, blue: 255 - blue }
    }
    /// Brightness (`255 − byte`) of red, green, blue.
    pub const fn brightness(&self) -> [u8; 3] {
        [255 - self.red, 255 - self.green, 255 - self.blue]
    }
}
impl Fixed<3> for LedCurrent {
    fn to_array(&self) -> [u8; 3] {
        [self.red, self.green, self.blue]
    }
    fn from_array(b: [u8; 3]) -> Result<Self> {
        Ok(LedCurrent { red: b[0], green: b[1], blue: b[2] })
    }
}
fixed_command!(LedCurrent, 3, 0x0B01, Some(0x4B), "LED current", Write);
impl Register for LedCurrent {}

byte_enum! {
    /// LED PWM polarity `0x1A05` (I2C 0x0B).
    pub enum LedPwmPolarity {
        /// 0: normal (255 = maximum PWM duty).
        Normal = 0,
        /// 1: inverted.
        Inverted = 1,
    }
}
fixed_command!(LedPwmPolarity, 1, 0x1A05, Some(0x0B), "LED PWM polarity", Write);
impl Register for LedPwmPolarity {}

/// LED strobe delay: rising then falling edge, 107.2 ns per step; 0x00 = −20.05 µs,
/// 0xBB = 0, 0xFF = +7.29 µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StrobeDelay {
    /// Rising-edge delay code.
    pub rising: u8,
    /// Falling-edge delay code.
    pub falling: u8,
}
impl StrobeDelay {
    /// Code of zero delay.
    pub const ZERO: u8 = 0xBB;

    /// Delay of a code in ns: `(code − 0xBB) · 107.2`.
    pub fn delay_ns(code: u8) -> f32 {
        (code as f32 - Self::ZERO as f32) * 107.2
    }
}
impl Default for StrobeDelay {
    fn default() -> Self {
        StrobeDelay { rising: Self::ZERO, falling: Self::ZERO }
    }
}
impl Fixed<2> for StrobeDelay {
    fn to_array(&self) -> [u8; 2] {
        [self.rising, self.falling]
    }
    fn from_array(b: [u8; 2]) -> Result<Self> {
        Ok(StrobeDelay { rising: b[0], falling: b[1] })
    }
}

macro_rules! strobe {
    ($(#[$m:meta])* $t:ident, $code:literal, $i2c:literal, $name:literal) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $t(pub StrobeDelay);
        impl Fixed<2> for $t {
            fn to_array(&self) -> [u8; 2] {
                self.0.to_array()
            }
            fn from_array(b: [u8; 2]) -> Result<Self> {
                Ok($t(StrobeDelay::from_array(b)?))
            }
        }
        fixed_command!($t, 2, $code, Some($i2c), $name, Write);
        impl Register for $t {}
    };
}

strobe! {
    /// Red LED strobe delay `0x1A1F` (I2C 0x6C).
    RedStrobeDelay, 0x1A1F, 0x6C, "Red LED strobe delay"
}
strobe! {
    /// Green LED strobe delay `0x1A20` (I2C 0x6D).
    GreenStrobeDelay, 0x1A20, 0x6D, "Green LED strobe delay"
}
strobe! {
    /// Blue LED strobe delay `0x1A21` (I2C 0x6E).
    BlueStrobeDelay, 0x1A21, 0x6E, "Blue LED strobe delay"
}
