//! The guided capture on a real rig: pose by pose, live corner detection and coverage feedback.
//!
//! The loop runs over any [`PoseSource`] (a camera that can grab the board under flat light
//! and the fringe folders of a pose); the host adapts its camera backend to it. For each pose
//! it grabs a live frame, detects the board, reports how much new image area the pose would
//! cover, and keeps the pose only when the board was found.

use std::path::Path;

use crate::CalibError;
use crate::board::Board;
use crate::detect::{self, Image};
use crate::folder::MIN_POSES;

/// The error of a [`PoseSource`]: the device's own error, kept whole (with its causes).
pub type SourceError = Box<dyn std::error::Error + Send + Sync>;

/// What the guided loop needs from the rig.
pub trait PoseSource {
    /// A live frame under flat white light.
    fn grab(&mut self) -> Result<Image, SourceError>;
    /// Writes `dir/board.png`, `dir/vertical/` and `dir/horizontal/` for the current pose.
    fn capture_pose(&mut self, dir: &Path) -> Result<(), SourceError>;
}

/// Feedback on one live frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    /// The corners found, if any.
    pub corners: Option<Vec<[f64; 2]>>,
    /// Why not, when not.
    pub problem: Option<String>,
    /// Share of the 10 × 8 image cells covered by the poses kept so far plus this one.
    pub coverage: f64,
}

/// Accumulated coverage of the kept poses.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Coverage {
    cells: Vec<bool>,
}

impl Coverage {
    fn mark(cells: &mut [bool], img: &Image, corners: &[[f64; 2]]) {
        for c in corners {
            let i = (c[0] / img.width as f64 * 10.0) as usize;
            let j = (c[1] / img.height as f64 * 8.0) as usize;
            if i < 10 && j < 8 {
                cells[j * 10 + i] = true;
            }
        }
    }

    /// Feedback for `img`, without keeping it.
    pub fn look(&self, img: &Image, cols: usize, rows: usize) -> Feedback {
        let mut cells = if self.cells.is_empty() { vec![false; 80] } else { self.cells.clone() };
        match detect::detect_checkerboard(img, cols, rows) {
            Ok(c) => {
                Self::mark(&mut cells, img, &c);
                let coverage = cells.iter().filter(|&&c| c).count() as f64 / 80.0;
                Feedback { corners: Some(c), problem: None, coverage }
            }
            Err(e) => Feedback {
                corners: None,
                problem: Some(e.to_string()),
                coverage: self.cells.iter().filter(|&&c| c).count() as f64 / 80.0,
            },
        }
    }

    /// Share of the 10 × 8 image cells covered by the kept poses.
    pub fn share(&self) -> f64 {
        self.cells.iter().filter(|&&c| c).count() as f64 / 80.0
    }

    /// Keeps the corners of an accepted pose.
    pub fn keep(&mut self, img: &Image, corners: &[[f64; 2]]) {
        if self.cells.is_empty() {
            self.cells = vec![false; 80];
        }
        Self::mark(&mut self.cells, img, corners);
    }
}

/// How many poses the guided capture keeps, and how many live frames it looks at at most.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GuidedOptions {
    /// Poses to keep.
    pub poses: usize,
    /// Live frames to look at before giving up.
    pub max_frames: usize,
}

impl Default for GuidedOptions {
    fn default() -> Self {
        Self { poses: 15, max_frames: 60 }
    }
}

/// The regions of a 3 × 3 division of the image less than half covered by the kept poses'
/// corners (counted on the 10 × 8 coverage cells), named for the user ("top left", ...).
pub fn uncovered_regions(coverage: &Coverage) -> Vec<&'static str> {
    const NAMES: [&str; 9] = [
        "top left",
        "top",
        "top right",
        "left",
        "centre",
        "right",
        "bottom left",
        "bottom",
        "bottom right",
    ];
    let (mut covered, mut total) = ([0usize; 9], [0usize; 9]);
    for j in 0..8 {
        for i in 0..10 {
            let region = (j * 3 / 8) * 3 + i * 3 / 10;
            total[region] += 1;
            if coverage.cells.get(j * 10 + i).copied().unwrap_or(false) {
                covered[region] += 1;
            }
        }
    }
    (0..9).filter(|&r| 2 * covered[r] < total[r]).map(|r| NAMES[r]).collect()
}

/// The guided capture: looks at live frames one by one, says for each whether the board was
/// found and what coverage it would add, captures every pose whose board was found into
/// `dir/pose_NN/` (board under flat light and both fringe folders) and writes `dir/calib.toml`.
/// Returns the number of poses kept.
///
/// Fails with [`CalibError::TooFewPoses`] when fewer than 3 poses were kept within
/// `opts.max_frames` frames.
pub fn run(
    source: &mut dyn PoseSource,
    dir: &Path,
    board: &Board,
    opts: &GuidedOptions,
    say: &mut dyn FnMut(&str),
) -> Result<usize, CalibError> {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    std::fs::create_dir_all(dir)
        .map_err(|source| CalibError::Io { path: dir.to_owned(), source })?;
    let mut coverage = Coverage::default();
    let mut kept = 0;
    for frame in 0..opts.max_frames {
        if kept == opts.poses {
            break;
        }
        let img = source
            .grab()
            .map_err(|source| CalibError::Source { step: format!("live frame {frame}"), source })?;
        let before = coverage.share();
        let fb = coverage.look(&img, cols, rows);
        let Some(corners) = fb.corners else {
            say(&format!(
                "frame {frame}: {}: move the board fully into view, facing the camera and projector",
                fb.problem.unwrap_or_default()
            ));
            continue;
        };
        let name = format!("pose_{kept:02}");
        source
            .capture_pose(&dir.join(&name))
            .map_err(|source| CalibError::Source { step: name.clone(), source })?;
        coverage.keep(&img, &corners);
        kept += 1;
        let missing = uncovered_regions(&coverage);
        let hint = if missing.is_empty() {
            "every part of the image has corners; keep varying the tilt".to_owned()
        } else {
            format!("few corners yet at the {}", missing.join(", "))
        };
        say(&format!(
            "frame {frame}: board found, kept as {name} ({kept}/{}): coverage {:.0}% (+{:.0}%); {hint}",
            opts.poses,
            100.0 * fb.coverage,
            100.0 * (fb.coverage - before)
        ));
    }
    if kept < MIN_POSES {
        return Err(CalibError::TooFewPoses {
            dir: dir.to_owned(),
            usable: kept,
            detail: format!("poses with the board found in {} live frames", opts.max_frames),
        });
    }
    let p = dir.join("calib.toml");
    std::fs::write(&p, board.to_toml()).map_err(|source| CalibError::Io { path: p, source })?;
    Ok(kept)
}
