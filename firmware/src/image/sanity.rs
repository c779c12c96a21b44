//! Plausibility of a parsed image beyond its structure: what a well-formed image can still get
//! wrong, and what the projector would then do.
//!
//! - A splash image wider than the DMD's 912 columns or taller than its 1140 rows cannot be
//!   displayed (its header is corrupt, or it was built for another device): an error.
//! - Any other size than 912×1140 is displayable (e.g. the 4-line composites of a pattern
//!   sequence) but worth a warning naming the size.
//! - A flash-table boot address of 0 points the bootloader at nothing: the projector would not
//!   start the application. An error for flashing; reported by every reader.

use core::fmt;

use super::splash::{PATTERN_HEIGHT, PATTERN_WIDTH};
use super::{FlashImage, SplashHeader};

/// One finding of [`check_plausible`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Finding {
    /// Splash image `index` is larger than the DMD.
    SplashTooLarge {
        /// Blob index.
        index: u16,
        /// Header width.
        width: u16,
        /// Header height.
        height: u16,
    },
    /// Splash image `index` has another size than 912×1140.
    SplashOtherSize {
        /// Blob index.
        index: u16,
        /// Header width.
        width: u16,
        /// Header height.
        height: u16,
    },
    /// The flash table's boot address is 0.
    BootAddressZero,
}

impl Finding {
    /// True when the image must not be read at all (decoding would trust a corrupt header).
    pub fn is_error(&self) -> bool {
        matches!(self, Finding::SplashTooLarge { .. })
    }

    /// True when the image must not be flashed (every error, and a boot address of 0).
    pub fn blocks_flashing(&self) -> bool {
        self.is_error() || matches!(self, Finding::BootAddressZero)
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (w, h) = (PATTERN_WIDTH, PATTERN_HEIGHT);
        match *self {
            Finding::SplashTooLarge { index, width, height } => write!(
                f,
                "splash image {index}: header claims {width}x{height}, larger than the {w}x{h} DMD (corrupt header?)"
            ),
            Finding::SplashOtherSize { index, width, height } => {
                write!(f, "splash image {index} is {width}x{height}, not the DMD's {w}x{h}")
            }
            Finding::BootAddressZero => write!(
                f,
                "flash table: boot address is 0x00000000; the bootloader would not find the application"
            ),
        }
    }
}

/// The finding for one splash header, if any.
pub fn check_splash(index: u16, h: &SplashHeader) -> Option<Finding> {
    let (width, height) = (h.width, h.height);
    if width > PATTERN_WIDTH || height > PATTERN_HEIGHT {
        Some(Finding::SplashTooLarge { index, width, height })
    } else if (width, height) != (PATTERN_WIDTH, PATTERN_HEIGHT) {
        Some(Finding::SplashOtherSize { index, width, height })
    } else {
        None
    }
}

/// Calls `report` with every finding of `img`: the boot address, then each splash image.
pub fn check_plausible(img: &FlashImage<'_>, mut report: impl FnMut(Finding)) {
    if img.table().boot_address == 0 {
        report(Finding::BootAddressZero);
    }
    for b in img.blobs() {
        if let Some(f) = check_splash(b.index, &b.header) {
            report(f);
        }
    }
}
