//! The recipe of `fringe firmware build`: a base image, new splash images (composites of bit
//! planes, or 24-bit images stored as they are) from a first index on, and optionally a new
//! default startup sequence, built into a new image with a chosen splash layout.

use alloc::vec;
use alloc::vec::Vec;

use super::plan::startup_from_plan;
use super::splash::{PATTERN_HEIGHT, PATTERN_WIDTH};
use super::{
    Composite, Compression, CompressionChoice, FlashImage, ImageBuilder, ImageError, SeqEntry,
    SplashLayout,
};
use crate::sequence::plan::SequencePlan;

/// A new splash image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NewSplash {
    /// A 24-bit composite, one word per DMD pixel (bit planes G0–G7, R0–R7, B0–B7).
    Planes(Vec<u32>),
    /// A 24-bit image as B,R,G bytes per pixel, stored as it is.
    Brg(Vec<u8>),
}

/// What to build from a base image.
#[derive(Debug, Clone)]
pub struct Recipe {
    /// Placement of the splash images in flash.
    pub layout: SplashLayout,
    /// Index of the first splash image replaced (later ones are appended past the end).
    pub first_image: usize,
    /// The new splash images, in index order.
    pub splash: Vec<NewSplash>,
    /// Compression of the new splash images.
    pub compression: CompressionChoice,
    /// Drop the base image's splash images after the new ones.
    pub drop_others: bool,
    /// A new default startup sequence, and whether it starts at power-up.
    pub startup: Option<(SequencePlan, bool)>,
}

/// A built image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Built {
    /// The image bytes.
    pub bytes: Vec<u8>,
    /// The compression each new splash image got, in index order from `first_image`.
    pub compressions: Vec<Compression>,
}

/// Builds `recipe` on `base`. The caller checks `first_image` against the base's splash count
/// and the new count against [`super::MAX_SPLASH`] first, to name its own options; the builder
/// refuses them too.
pub fn build(base: &FlashImage<'_>, recipe: &Recipe) -> Result<Built, ImageError> {
    let mut b = ImageBuilder::from_image(base);
    b.set_layout(recipe.layout);
    let mut compressions = Vec::with_capacity(recipe.splash.len());
    for (i, new) in recipe.splash.iter().enumerate() {
        let c = match new {
            NewSplash::Planes(w) => Composite::from_planes(PATTERN_WIDTH, PATTERN_HEIGHT, w)?,
            NewSplash::Brg(brg) => Composite::from_brg(PATTERN_WIDTH, PATTERN_HEIGHT, brg)?,
        };
        let idx = recipe.first_image + i;
        let comp = if idx < b.splash_count() {
            b.replace_splash(idx, &c, recipe.compression)?
        } else {
            b.append_splash(&c, recipe.compression)?.1
        };
        compressions.push(comp);
    }
    if recipe.drop_others {
        b.truncate_splash(recipe.first_image + recipe.splash.len());
    }
    if let Some((plan, autostart)) = &recipe.startup {
        let mut entries = vec![SeqEntry::default(); plan.steps().len()];
        let seq = startup_from_plan(plan, &mut entries, *autostart)?;
        b.set_startup(&seq)?;
    }
    Ok(Built { bytes: b.build()?, compressions })
}
