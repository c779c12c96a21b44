//! The guided capture on a real rig: pose by pose, live corner detection and coverage feedback.
//!
//! The loop runs over any [`PoseSource`] (a camera that can grab the board under flat light
//! and the fringe folders of a pose); the host adapts its camera backend to it. For each pose
//! it grabs a live frame, detects the board, reports how much new image area the pose would
//! cover, and keeps the pose only when the board was found.

use std::path::Path;

use crate::detect::{self, Image};

/// What the guided loop needs from the rig.
pub trait PoseSource {
    /// A live frame under flat white light.
    fn grab(&mut self) -> Result<Image, String>;
    /// Writes `dir/board.png`, `dir/vertical/` and `dir/horizontal/` for the current pose.
    fn capture_pose(&mut self, dir: &Path) -> Result<(), String>;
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

    /// Keeps the corners of an accepted pose.
    pub fn keep(&mut self, img: &Image, corners: &[[f64; 2]]) {
        if self.cells.is_empty() {
            self.cells = vec![false; 80];
        }
        Self::mark(&mut self.cells, img, corners);
    }
}
