//! # hillfit-config
//!
//! Every file's schema, declared once. A config file (INTERFACE.md "Config"): text in, a
//! validated [`Config`] out; it holds the forward model's sections (the `serde` structs
//! of `hillfit_model::params`, which therefore need no TOML parser), `[data]`, how
//! measured traces are read (`hillfit_data::DataOptions`), and `[estimate]`, the
//! estimator's options ([`estimate`]). FIT.toml ([`fit`]), SWEEP.toml ([`sweep`]) and
//! DESIGN.toml ([`design`]) are built from the same model sections by
//! `config_sections!`, so a new section reaches every file kind; the crates that run
//! them (`hillfit-inverse`, `hillfit-study`) check what needs their work.

use std::ops::{Deref, DerefMut};

pub use hillfit_data::DataOptions;
pub mod design;
pub mod estimate;
pub mod fit;
pub mod sweep;

pub use estimate::{EstimateOptions, SeeExtension};
pub use hillfit_model::ConfigError;

hillfit_model::config_sections! {
    /// The file as written: the model's sections, then `[data]` and `[estimate]`.
    #[derive(Clone, Default, PartialEq, ::serde::Serialize)]
    struct File {
        #[serde(default)]
        pub data: DataOptions,
        #[serde(default)]
        pub estimate: EstimateOptions,
    }
}

/// A whole config file: the forward model's config, and the reader's and the
/// estimator's options. It reads as the model's config (`Deref`), so `cfg.muscle` and
/// `simulate(&cfg)` work on it directly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Config {
    pub model: hillfit_model::Config,
    /// How measured traces are read (estimation, fitting).
    pub data: DataOptions,
    /// The estimator's options.
    pub estimate: EstimateOptions,
}

impl Deref for Config {
    type Target = hillfit_model::Config;
    fn deref(&self) -> &hillfit_model::Config {
        &self.model
    }
}

impl DerefMut for Config {
    fn deref_mut(&mut self) -> &mut hillfit_model::Config {
        &mut self.model
    }
}

impl From<File> for Config {
    fn from(f: File) -> Self {
        let File { muscle, activation, protocol, energetics, passive, solver, output, data, estimate } = f;
        let model = hillfit_model::Config { muscle, activation, protocol, energetics, passive, solver, output };
        Config { model, data, estimate }
    }
}

impl From<&Config> for File {
    fn from(c: &Config) -> Self {
        let m = c.model.clone();
        File {
            muscle: m.muscle,
            activation: m.activation,
            protocol: m.protocol,
            energetics: m.energetics,
            passive: m.passive,
            solver: m.solver,
            output: m.output,
            data: c.data.clone(),
            estimate: c.estimate.clone(),
        }
    }
}

impl Config {
    /// Check every value against its documented range: the model's sections (with the
    /// limits that couple them, such as the calcium model's pulses), then `[data]` and
    /// `[estimate]`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let m = &self.model;
        m.validate()?;
        self.data.validate()?;
        if m.passive.is_some() && self.data.force_offset == hillfit_data::Offset::Keyword("baseline".into()) {
            return Err(ConfigError::Invalid {
                key: "data.force_offset".into(),
                value: "\"baseline\"".into(),
                rule: "is refused with a [passive] element: the baseline is passive force, which the element \
                           carries (MODEL.md §9.2); give a value instead"
                    .into(),
            });
        }
        self.estimate.validate()
    }

    /// The config as TOML text (the sections in the order of a config file).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(&File::from(self))
    }
}

/// Parse a TOML config and validate it. Errors name the line (syntax, unknown or
/// mistyped keys) or the key (values out of range).
///
/// ```
/// let cfg = hillfit_config::parse("[protocol]\nduty = 0.3\n")?;
/// assert_eq!(cfg.protocol.duty, 0.3);
/// assert_eq!(cfg.muscle.vmax, 3.8); // every other key at its default
///
/// let e = hillfit_config::parse("[protocol]\nduty = 1.5\n").unwrap_err();
/// assert!(e.to_string().contains("protocol.duty = 1.5"), "{e}");
/// # Ok::<(), hillfit_config::ConfigError>(())
/// ```
///
/// # Errors
///
/// [`ConfigError::Parse`] for text that is not TOML or has an unknown or mistyped key
/// (the message starts with the line and column), [`ConfigError::Invalid`] for a value
/// outside its range (naming the key, the value and the rule).
pub fn parse(text: &str) -> Result<Config, ConfigError> {
    let file: File = hillfit_data::toml_file::parse(text).map_err(|e| ConfigError::Parse(e.message))?;
    let cfg = Config::from(file);
    cfg.validate()?;
    Ok(cfg)
}
