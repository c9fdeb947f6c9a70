//! Detector options: a TOML file holding a [`FluxConfig`], overridden by command-line options.

use std::path::{Path, PathBuf};

use clap::Args;
use fluxcore::{FluxConfig, PipelineConfig, Preset, Threshold};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{CliError, Result};

/// Flux tensor detector options shared by the subcommands.
#[derive(Args, Debug, Clone, Default)]
pub struct FluxArgs {
    /// TOML file holding detector settings (keys: n_ds, n_dt, n_as, n_at, threshold,
    /// noise_factor, closing_radius, fill_holes, min_area; missing keys keep the preset's
    /// values, unknown keys are an error). Options given on the command line override the
    /// file.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Starting point of the settings: `default`, or `paper` for exactly the paper's
    /// detector (T = 4) [default: default]
    #[arg(long, value_name = "NAME")]
    pub preset: Option<Preset>,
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
    /// T: threshold on trace(J_F): `auto` estimates the sensor's noise and sets T from it,
    /// a number is a fixed T in squared input units per pixel per frame (the paper's 4 for
    /// 8-bit video; it scales with the square of the gain) [default: auto; paper preset: 4]
    #[arg(long, value_name = "auto|T")]
    pub threshold: Option<Threshold>,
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
        let base = PipelineConfig::preset(self.preset.unwrap_or_default()).flux;
        let mut cfg = match &self.config {
            Some(path) => load_config(path, &base)?,
            None => base,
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

/// Reads a [`FluxConfig`] from a TOML file over `base`; the error names the file, the line
/// and the key.
pub fn load_config(path: &Path, base: &FluxConfig) -> Result<FluxConfig> {
    let text = read_config(path)?;
    parse_config(&text, base).map_err(|message| CliError::ConfigFile {
        path: path.to_path_buf(),
        message,
    })
}

/// Reads a [`PipelineConfig`] (tables `[flux]`, `[motion]`, `[segment.*]`, `[track]`,
/// optional top-level `preset`, `object_scale` and `homography`) from a TOML file and
/// validates it. `preset`, when given, replaces the file's; the error names the file, the
/// line and the key.
pub fn load_pipeline_config(path: &Path, preset: Option<Preset>) -> Result<PipelineConfig> {
    let text = read_config(path)?;
    let fail = |message: String| CliError::ConfigFile {
        path: path.to_path_buf(),
        message,
    };
    // Parsed once into the layout alone for errors that name their line.
    let file: PipelineFile = parse_toml(&text).map_err(fail)?;
    let base = PipelineConfig::preset(preset.or(file.preset).unwrap_or_default());
    let cfg = overlay(&base, &text).map_err(fail)?;
    cfg.validate().map_err(|e| fail(e.to_string()))?;
    Ok(cfg)
}

/// The settings of `track`: the preset, then the file, validated.
pub fn pipeline_config(path: Option<&Path>, preset: Option<Preset>) -> Result<PipelineConfig> {
    match path {
        Some(p) => load_pipeline_config(p, preset),
        None => Ok(PipelineConfig::preset(preset.unwrap_or_default())),
    }
}

/// The layout of a pipeline config file, for checking it.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct PipelineFile {
    preset: Option<Preset>,
    object_scale: Option<fluxcore::ObjectScale>,
    homography: Option<fluxcore::Homography>,
    flux: Option<FluxConfig>,
    motion: Option<fluxcore::MotionConfig>,
    segment: Option<fluxcore::SegmentConfig>,
    track: Option<fluxcore::TrackConfig>,
}

fn read_config(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| CliError::ConfigFile {
        path: path.to_path_buf(),
        message: format!("cannot read it: {e}"),
    })
}

/// Parses TOML text into a [`FluxConfig`] over `base`; the error says where and what.
fn parse_config(text: &str, base: &FluxConfig) -> std::result::Result<FluxConfig, String> {
    parse_toml::<FluxConfig>(text)?;
    overlay(base, text)
}

/// `base` with the keys of the TOML `text` replaced (`preset` aside).
fn overlay<T: Serialize + DeserializeOwned>(
    base: &T,
    text: &str,
) -> std::result::Result<T, String> {
    let mut over: toml::Table = parse_toml(text)?;
    over.remove("preset");
    let mut merged = toml::Table::try_from(base).map_err(|e| e.to_string())?;
    merge(&mut merged, over);
    toml::Value::Table(merged)
        .try_into()
        .map_err(|e: toml::de::Error| e.message().trim_end().to_string())
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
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
        assert_eq!(d.threshold, Threshold::Auto);
        assert_eq!(FluxConfig::paper().threshold, Threshold::Fixed(4.0));
        assert!(d.fill_holes);
    }

    #[test]
    fn file_then_command_line() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let base = FluxConfig::default();
        let cfg = parse_config("n_at = 5\nthreshold = 9.5\nfill_holes = false\n", &base)?;
        assert_eq!(cfg.n_at, 5);
        assert_eq!(cfg.threshold, Threshold::Fixed(9.5));
        assert!(!cfg.fill_holes);
        assert_eq!(cfg.n_ds, 5);
        let args = FluxArgs {
            threshold: Some(Threshold::Fixed(2.0)),
            min_area: Some(0),
            ..Default::default()
        };
        let cfg = args.resolve()?;
        assert_eq!((cfg.threshold, cfg.min_area), (Threshold::Fixed(2.0), 0));
        let paper = FluxArgs {
            preset: Some(Preset::Paper),
            ..Default::default()
        };
        assert_eq!(paper.resolve()?, FluxConfig::paper());
        Ok(())
    }

    #[test]
    fn unknown_key_is_named() {
        let err = parse_config("n_ds = 5\nthreshhold = 3\n", &FluxConfig::default()).unwrap_err();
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
