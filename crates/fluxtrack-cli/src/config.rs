//! Detector options: a TOML file holding a [`FluxConfig`], overridden by command-line options.

use std::path::{Path, PathBuf};

use clap::Args;
use fluxcore::{FluxConfig, PipelineConfig};

use crate::error::{CliError, Result};

/// Flux tensor detector options shared by the subcommands.
#[derive(Args, Debug, Clone, Default)]
pub struct FluxArgs {
    /// TOML file holding detector settings (keys: n_ds, n_dt, n_as, n_at, threshold,
    /// closing_radius, fill_holes, min_area; missing keys keep their defaults, unknown keys
    /// are an error). Options given on the command line override the file.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// n_ds: length of the spatial derivative/smoothing filters, 3, 5 or 7 [default: 5]
    #[arg(long, value_name = "N")]
    pub n_ds: Option<usize>,
    /// n_dt: length of the temporal derivative filter, 3, 5 or 7 [default: 5]
    #[arg(long, value_name = "N")]
    pub n_dt: Option<usize>,
    /// W = n_as: side of the spatial averaging window, odd [default: 9]
    #[arg(long, value_name = "N")]
    pub n_as: Option<usize>,
    /// n_at: length of the temporal averaging window, odd [default: 7]
    #[arg(long, value_name = "N")]
    pub n_at: Option<usize>,
    /// T: threshold on trace(J_F), in squared input units per pixel per frame. 4 suits
    /// 8-bit video; scale it by the square of the gain for 16-bit input (e.g. 4 * 257^2 =
    /// 264196 for a full-range 16-bit copy of 8-bit video) [default: 4]
    #[arg(long, value_name = "T")]
    pub threshold: Option<f32>,
    /// Radius r of the (2r+1)x(2r+1) square closing joining motion fragments; 0 disables it
    /// [default: 2]
    #[arg(long, value_name = "R")]
    pub closing_radius: Option<usize>,
    /// Do not fill holes inside motion blobs [default: holes are filled]
    #[arg(long, conflicts_with = "fill_holes")]
    pub no_fill_holes: bool,
    /// Fill holes inside motion blobs (overrides `fill_holes = false` in a config file)
    #[arg(long)]
    pub fill_holes: bool,
    /// Remove motion blobs (8-connected) smaller than this many pixels; 0 keeps all
    /// [default: 20]
    #[arg(long, value_name = "PIXELS")]
    pub min_area: Option<usize>,
}

impl FluxArgs {
    /// The configuration: the defaults, then the file's values, then the command line's;
    /// validated.
    pub fn resolve(&self) -> Result<FluxConfig> {
        let mut cfg = match &self.config {
            Some(path) => load_config(path)?,
            None => FluxConfig::default(),
        };
        if let Some(v) = self.n_ds {
            cfg.n_ds = v;
        }
        if let Some(v) = self.n_dt {
            cfg.n_dt = v;
        }
        if let Some(v) = self.n_as {
            cfg.n_as = v;
        }
        if let Some(v) = self.n_at {
            cfg.n_at = v;
        }
        if let Some(v) = self.threshold {
            cfg.threshold = v;
        }
        if let Some(v) = self.closing_radius {
            cfg.closing_radius = v;
        }
        if self.no_fill_holes {
            cfg.fill_holes = false;
        }
        if self.fill_holes {
            cfg.fill_holes = true;
        }
        if let Some(v) = self.min_area {
            cfg.min_area = v;
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Reads a [`FluxConfig`] from a TOML file; the error names the file, the line and the key.
pub fn load_config(path: &Path) -> Result<FluxConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError::ConfigFile {
        path: path.to_path_buf(),
        message: format!("cannot read it: {e}"),
    })?;
    parse_config(&text).map_err(|message| CliError::ConfigFile {
        path: path.to_path_buf(),
        message,
    })
}

/// Reads a [`PipelineConfig`] (tables `[flux]`, `[segment.*]`, `[track]`) from a TOML
/// file and validates it; the error names the file, the line and the key.
pub fn load_pipeline_config(path: &Path) -> Result<PipelineConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError::ConfigFile {
        path: path.to_path_buf(),
        message: format!("cannot read it: {e}"),
    })?;
    let cfg: PipelineConfig = parse_toml(&text).map_err(|message| CliError::ConfigFile {
        path: path.to_path_buf(),
        message,
    })?;
    cfg.validate().map_err(|e| CliError::ConfigFile {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(cfg)
}

/// Parses TOML text into a [`FluxConfig`]; the error says where and what.
fn parse_config(text: &str) -> std::result::Result<FluxConfig, String> {
    parse_toml(text)
}

/// Parses TOML text into a config struct; the error says where and what.
fn parse_toml<T: serde::de::DeserializeOwned>(text: &str) -> std::result::Result<T, String> {
    toml::from_str::<T>(text).map_err(|e| {
        let message = e.message().trim_end().to_string();
        match e.span() {
            Some(span) => {
                let line = text
                    .get(..span.start)
                    .map_or(1, |s| s.matches('\n').count() + 1);
                format!("line {line}: {message}")
            }
            None => message,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn help_defaults_match_the_library() {
        // The `[default: ...]` texts above are written out by hand.
        let d = FluxConfig::default();
        assert_eq!(
            (d.n_ds, d.n_dt, d.n_as, d.n_at, d.closing_radius, d.min_area),
            (5, 5, 9, 7, 2, 20)
        );
        assert_eq!(d.threshold, 4.0);
        assert!(d.fill_holes);
    }

    #[test]
    fn file_then_command_line() {
        let cfg = parse_config("n_at = 5\nthreshold = 9.5\nfill_holes = false\n").unwrap();
        assert_eq!(cfg.n_at, 5);
        assert_eq!(cfg.threshold, 9.5);
        assert!(!cfg.fill_holes);
        assert_eq!(cfg.n_ds, 5);
        let args = FluxArgs {
            threshold: Some(2.0),
            min_area: Some(0),
            ..Default::default()
        };
        let cfg = args.resolve().unwrap();
        assert_eq!((cfg.threshold, cfg.min_area), (2.0, 0));
    }

    #[test]
    fn unknown_key_is_named() {
        let err = parse_config("n_ds = 5\nthreshhold = 3\n").unwrap_err();
        assert!(err.contains("threshhold"), "{err}");
        assert!(err.contains("line 2"), "{err}");
    }

    #[test]
    fn invalid_values_are_rejected() {
        let args = FluxArgs {
            n_ds: Some(4),
            ..Default::default()
        };
        let err = args.resolve().unwrap_err().to_string();
        assert!(err.contains("n_ds"), "{err}");
    }
}
