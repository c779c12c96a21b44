//! The calibration target: `calib.toml`'s `[board]` table or `--board 9x7 --square 20`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use fringe_recon::io::safe_read::InputError;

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

impl BoardKind {
    /// The name in `calib.toml`.
    pub fn name(self) -> &'static str {
        match self {
            BoardKind::Checkerboard => "checkerboard",
            BoardKind::Circles => "circles",
        }
    }
}

/// A board description no target has, naming the field and its limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoardError {
    /// The size is not written `COLSxROWS`.
    #[error("board must be COLSxROWS inner corners, e.g. 9x7 (got '{text}')")]
    Syntax {
        /// The text given.
        text: String,
    },
    /// Too few or too many points along a side.
    #[error("board cols and rows must be 2..=100 inner corners (got {cols}x{rows})")]
    Size {
        /// Columns given.
        cols: u32,
        /// Rows given.
        rows: u32,
    },
    /// A square side or circle spacing out of range.
    #[error("board {field} must be in (0, 1000) mm (got {value})")]
    Pitch {
        /// `square_mm` or `spacing_mm`.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// No square side or circle spacing.
    #[error("a {kind} board needs {field}")]
    MissingPitch {
        /// `checkerboard` or `circles`.
        kind: &'static str,
        /// `square_mm` or `spacing_mm`.
        field: &'static str,
    },
}

impl Board {
    /// A checkerboard of `cols × rows` inner corners and `square` mm squares.
    pub fn checkerboard(cols: u32, rows: u32, square: f64) -> Result<Self, BoardError> {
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

    /// A checkerboard from its size written `COLSxROWS` (inner corners) and `square` mm.
    pub fn from_args(board: &str, square: f64) -> Result<Self, BoardError> {
        let syntax = || BoardError::Syntax { text: board.to_owned() };
        let (c, r) = board.split_once(['x', 'X']).ok_or_else(syntax)?;
        let parse = |s: &str| s.trim().parse::<u32>().map_err(|_| syntax());
        Self::checkerboard(parse(c)?, parse(r)?, square)
    }

    /// The spacing between neighbouring points, mm.
    pub fn pitch(&self) -> f64 {
        match self.kind {
            BoardKind::Checkerboard => self.square_mm.unwrap_or(f64::NAN),
            BoardKind::Circles => self.spacing_mm.unwrap_or(f64::NAN),
        }
    }

    /// Checks the values; the error names the field and its limit.
    pub fn check(&self) -> Result<(), BoardError> {
        let (cols, rows) = (self.cols, self.rows);
        if !(2..=100).contains(&cols) || !(2..=100).contains(&rows) {
            return Err(BoardError::Size { cols, rows });
        }
        let (field, v) = match self.kind {
            BoardKind::Checkerboard => ("square_mm", self.square_mm),
            BoardKind::Circles => ("spacing_mm", self.spacing_mm),
        };
        match v {
            Some(v) if v.is_finite() && v > 0.0 && v < 1000.0 => Ok(()),
            Some(value) => Err(BoardError::Pitch { field, value }),
            None => Err(BoardError::MissingPitch { kind: self.kind.name(), field }),
        }
    }

    /// Reads the `[board]` table of `dir/calib.toml`.
    pub fn load(dir: &Path) -> Result<Self, CalibError> {
        let path = dir.join(CALIB_FILE);
        let text = fringe_recon::io::safe_read::read_text(&path).map_err(|e| match e {
            InputError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
                CalibError::NoBoard { dir: dir.to_owned() }
            }
            e => CalibError::File(e),
        })?;
        let t: CalibToml = toml::from_str(&text).map_err(|e| CalibError::Input {
            path: path.clone(),
            message: e.message().to_owned(),
        })?;
        t.board.check().map_err(|source| CalibError::Board { path, source })?;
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
