//! `reconstruction.json`, the manifest `fringe reconstruct` writes last into its OUT folder:
//! the one type of [`fringe_recon::manifest`], read leniently (every field optional, unknown
//! fields kept in [`Manifest::extra`] and listed in the report), so a newer writer never breaks
//! an older report.

pub use fringe_recon::manifest::{
    Entries, FtpInfo, FtpWindow, MANIFEST_FILE, Manifest, ManifestError, PanelEntry,
};

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn parses_a_manifest_and_keeps_unknown_fields() {
        let text = r#"{"tool":"fringe","version":"0.1.0","capture":"/abs/cap","method":"phase-shift",
          "unwrap":"heterodyne","width":1280,"height":1024,"frequencies":[73,64,56],"steps":4,
          "valid_fraction":0.93,"files":["phase.npy","modulation.npy"],
          "truth":{"rms_phase_error_rad":0.0061,"wrong_order_fraction":0.0},
          "panels":[{"file":"intermediate/wrapped_f73.npy","kind":"wrapped_phase","title":"Wrapped phase, f = 73","equation":"eq. 10"}],
          "ftp":{"window":{"shape":"hann","center":[40.5,-1.0],"radius":[20,18]},"spectrum":"intermediate/spectrum.npy"},
          "warnings":["12.5% of pixels below modulation threshold 5.0"],
          "gamma":{"estimated":2.2}}"#;
        let m = Manifest::parse(text, Path::new("x.json")).unwrap();
        assert_eq!(m.width, Some(1280));
        assert_eq!(m.frequencies, [73, 64, 56]);
        assert_eq!(m.panels[0].kind, "wrapped_phase");
        assert_eq!(m.panels[0].equation.as_deref(), Some("eq. 10"));
        let w = m.entries.ftp.as_ref().unwrap().window.as_ref().unwrap();
        assert_eq!((w.shape.as_str(), w.center, w.radius), ("hann", [40.5, -1.0], [20.0, 18.0]));
        assert!(m.is_ftp());
        assert_eq!(m.entries.gamma.as_ref().unwrap().estimated, Some(2.2));
        assert!(!m.extra.contains_key("gamma"));
        assert_eq!(m.extra["truth"]["rms_phase_error_rad"], 0.0061);
    }

    #[test]
    fn bad_json_names_the_file() {
        let e = Manifest::parse("{", Path::new("/o/reconstruction.json")).unwrap_err();
        assert!(e.to_string().contains("/o/reconstruction.json"), "{e}");
        let e = Manifest::load(Path::new("/nonexistent-dir")).unwrap_err();
        assert!(e.to_string().contains("not found"), "{e}");
    }
}
