//! Application-mode state of the emulated DLPC350 (readable by tests and the simulator).

use fringe_protocol::prelude::*;

/// State of the pattern sequencer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sequencer {
    /// Stopped: the next start begins at the first pattern.
    Stopped,
    /// Paused: the next start re-displays the current pattern.
    Paused,
    /// Running.
    Running,
}

/// Which LUT the mailbox has open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mailbox {
    /// Closed.
    Closed,
    /// Image-index LUT.
    ImageLut,
    /// Pattern LUT.
    PatternLut,
    /// Variable-exposure LUT.
    VarExpLut,
}

/// Everything the application firmware keeps, as written through the protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct AppState {
    /// Power mode.
    pub power: PowerControl,
    /// Video or pattern mode.
    pub display_mode: DisplayMode,
    /// Input source select (video path).
    pub input_source: InputSource,
    /// Pixel format.
    pub pixel_format: PixelFormat,
    /// Port clock.
    pub port_clock: PortClock,
    /// Data channel swap.
    pub channel_swap: DataChannelSwap,
    /// FPD mode.
    pub fpd_mode: FpdMode,
    /// Internal test pattern.
    pub test_pattern: TestPattern,
    /// Test pattern colours.
    pub test_pattern_color: TestPatternColor,
    /// Image loaded with 0x1A39.
    pub loaded_image: LoadImage,
    /// Image load timing request.
    pub image_load_timing: Option<ImageLoadTiming>,
    /// Long-axis flip.
    pub long_axis_flip: bool,
    /// Short-axis flip.
    pub short_axis_flip: bool,
    /// Crop/display area.
    pub display_area: DisplayArea,
    /// Pattern source (video port / flash).
    pub pattern_source: PatternSource,
    /// Trigger mode.
    pub trigger_mode: TriggerMode,
    /// Fixed exposure and period.
    pub exposure: ExposurePeriod,
    /// Fixed-exposure LUT config.
    pub pattern_config: PatternConfig,
    /// Var-exp LUT config.
    pub var_exp_config: VarExpConfig,
    /// Mailbox open state.
    pub mailbox: Mailbox,
    /// Mailbox offset (0x1A32).
    pub mailbox_offset: usize,
    /// Var-exp offset (0x1A3F).
    pub var_exp_offset: usize,
    /// Image-index LUT as written (flash image indexes, display order as sent).
    pub image_lut: Vec<u8>,
    /// Fixed-exposure pattern LUT as written.
    pub pattern_lut: Vec<PatternLutEntry>,
    /// Var-exp LUT entries as written (index = entry number).
    pub var_exp_lut: Vec<Option<VarExpLutData>>,
    /// Sequencer state.
    pub sequencer: Sequencer,
    /// Invert data.
    pub invert_data: bool,
    /// TRIG_OUT_1.
    pub trig_out1: TrigOut1,
    /// TRIG_OUT_2.
    pub trig_out2: TrigOut2,
    /// TRIG_IN_1 delay.
    pub trig_in1_delay: TrigIn1Delay,
    /// TRIG_IN_2 polarity.
    pub trig_in2: TrigIn2Polarity,
    /// LED enable.
    pub led_enable: LedEnable,
    /// LED current bytes (as sent; EVM: bigger = dimmer).
    pub led_current: LedCurrent,
    /// LED PWM polarity.
    pub led_polarity: LedPwmPolarity,
    /// Strobe delays R, G, B.
    pub strobe: [StrobeDelay; 3],
    /// Buffer frozen.
    pub buffer_frozen: bool,
    /// DMD parked.
    pub dmd_parked: bool,
    /// Gamma correction.
    pub gamma: bool,
    /// Last validation result (`None`: not validated since the last configuration change).
    pub validation: Option<ValidationStatus>,
    /// Status reads left that still report "validation running".
    pub validation_polls_left: u8,
}

impl AppState {
    /// Power-on defaults (TI firmware application-config defaults of PROTOCOL.md §4.5 where
    /// known: video mode, LED currents 0x97/0x78/0x7D, 500 000 µs exposure/period, flash
    /// source, trigger mode 1, delays 0xBB).
    pub fn power_on() -> Self {
        AppState {
            power: PowerControl::Normal,
            display_mode: DisplayMode::Video,
            input_source: InputSource { source: Source::Parallel, width: ParallelWidth::Bits24 },
            pixel_format: PixelFormat::Rgb444,
            port_clock: PortClock::A,
            channel_swap: DataChannelSwap::new(false, 4).expect("4 is a valid swap"),
            fpd_mode: FpdMode::new(1, true, 0).expect("valid FPD defaults"),
            test_pattern: TestPattern::Solid,
            test_pattern_color: TestPatternColor::new([0x3FF; 3], [0; 3]).expect("10-bit"),
            loaded_image: LoadImage { index: 0 },
            image_load_timing: None,
            long_axis_flip: false,
            short_axis_flip: false,
            display_area: DisplayArea::new(
                Rect { x: 0, y: 0, width: 1280, height: 800 },
                Rect { x: 0, y: 0, width: 1280, height: 800 },
            )
            .expect("full area"),
            pattern_source: PatternSource::Flash,
            trigger_mode: TriggerMode::InternalOrExternal,
            exposure: ExposurePeriod::new(500_000, 500_000).expect("in range"),
            pattern_config: PatternConfig::new(3, true, 3, 1).expect("in range"),
            var_exp_config: VarExpConfig::new(1, 1, 1, true).expect("in range"),
            mailbox: Mailbox::Closed,
            mailbox_offset: 0,
            var_exp_offset: 0,
            image_lut: Vec::new(),
            pattern_lut: Vec::new(),
            var_exp_lut: Vec::new(),
            sequencer: Sequencer::Stopped,
            invert_data: false,
            trig_out1: TrigOut1::new(false, 0xBB, 0xBB).expect("in range"),
            trig_out2: TrigOut2 { invert: false, rising: 0xBB },
            trig_in1_delay: TrigIn1Delay::new(0).expect("in range"),
            trig_in2: TrigIn2Polarity::Rising,
            led_enable: LedEnable::SEQUENCER,
            led_current: LedCurrent { red: 0x97, green: 0x78, blue: 0x7D },
            led_polarity: LedPwmPolarity::Normal,
            strobe: [StrobeDelay::default(); 3],
            buffer_frozen: false,
            dmd_parked: false,
            gamma: false,
            validation: None,
            validation_polls_left: 0,
        }
    }

    /// Main status byte: b0 parked, b1 running, b2 frozen, b3 gamma.
    pub fn main_status(&self) -> MainStatus {
        MainStatus(
            self.dmd_parked as u8
                | ((self.sequencer == Sequencer::Running) as u8) << 1
                | (self.buffer_frozen as u8) << 2
                | (self.gamma as u8) << 3,
        )
    }
}
