//! The calibration target: `calib.toml`'s `[board]` table or `--board 9x7 --square 20`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::CalibError;

/// The kind of target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoardKind {
    /// A checkerboard; `cols × rows` inner corners.
    Checkerboard,
    /// A symmetric grid of circles; `cols × rows` circle centres.
    Circles,
}

/// A calibration board. Corner (or circle) `(i, j)` is at `(i·s, j·s, 0)` in the board frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Board {
    /// The kind of target.
    pub kind: BoardKind,
    /// Inner corners (circles) along the board's x axis.
    pub cols: u32,
    /// Inner corners (circles) along its y axis.
    pub rows: u32,
    /// Square side of a checkerboard, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub square_mm: Option<f64>,
    /// Centre spacing of a circle grid, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing_mm: Option<f64>,
}

#[derive(Deserialize)]
struct CalibToml {
    board: Board,
}

impl Board {
    /// A checkerboard of `cols × rows` inner corners and `square` mm squares.
    pub fn checkerboard(cols: u32, rows: u32, square: f64) -> Result<Self, String> {
        let b = Board {
            kind: BoardKind::Checkerboard,
            cols,
            rows,
            square_mm: Some(square),
            spacing_mm: None,
        };
        b.check()?;
        Ok(b)
    }

    /// Parses `--board COLSxROWS` with `--square MM`.
    pub fn from_args(board: &str, square: f64) -> Result<Self, String> {
        let (c, r) = board.split_once(['x', 'X']).ok_or_else(|| {
            format!("--board must be COLSxROWS inner corners, e.g. 9x7 (got '{board}')")
        })?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| format!("--board must be COLSxROWS, e.g. 9x7 (got '{board}')"))
        };
        Self::checkerboard(parse(c)?, parse(r)?, square)
    }

    /// The spacing between neighbouring points, mm.
    pub fn pitch(&self) -> f64 {
        match self.kind {
            BoardKind::Checkerboard => self.square_mm.unwrap_or(f64::NAN),
            BoardKind::Circles => self.spacing_mm.unwrap_or(f64::NAN),
        }
    }

    /// Checks the values; the message names the field and its limit.
    pub fn check(&self) -> Result<(), String> {
        if !(2..=100).contains(&self.cols) || !(2..=100).contains(&self.rows) {
            return Err(format!(
                "board cols and rows must be 2..=100 inner corners (got {}x{})",
                self.cols, self.rows
            ));
        }
        let (name, v) = match self.kind {
            BoardKind::Checkerboard => ("square_mm", self.square_mm),
            BoardKind::Circles => ("spacing_mm", self.spacing_mm),
        };
        match v {
            Some(v) if v.is_finite() && v > 0.0 && v < 1000.0 => Ok(()),
            Some(v) => Err(format!("board {name} must be in (0, 1000) mm (got {v})")),
            None => Err(format!("a {:?} board needs {name}", self.kind).to_lowercase()),
        }
    }

    /// Reads the `[board]` table of `dir/calib.toml`.
    pub fn load(dir: &Path) -> Result<Self, CalibError> {
        let path = dir.join(CALIB_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                CalibError::NoBoard { dir: dir.to_owned() }
            } else {
                CalibError::Io { path: path.clone(), source: e }
            }
        })?;
        let t: CalibToml = toml::from_str(&text).map_err(|e| CalibError::Input {
            path: path.clone(),
            message: e.message().to_owned(),
        })?;
        t.board.check().map_err(|message| CalibError::Input { path, message })?;
        Ok(t.board)
    }

    /// The board-frame `(X, Y)` of every point, row-major (`j · cols + i`), mm.
    pub fn points(&self) -> Vec<[f64; 2]> {
        let s = self.pitch();
        (0..self.rows)
            .flat_map(|j| (0..self.cols).map(move |i| [f64::from(i) * s, f64::from(j) * s]))
            .collect()
    }

    /// The `calib.toml` text.
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            board: &'a Board,
        }
        toml::to_string(&Out { board: self }).expect("board serialises")
    }
}

/// Name of the board description in a calibration folder.
pub const CALIB_FILE: &str = "calib.toml";
