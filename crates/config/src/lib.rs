//! # hillfit-config
//!
//! The TOML side of hillfit's configs (INTERFACE.md "Config"): text in, a validated
//! [`Config`] out. The schema itself — sections, keys, defaults, ranges — is the
//! `serde` structs of `hillfit_model::params`, which therefore need no TOML parser; the
//! fit, sweep and design files embed the same sections.

pub use hillfit_model::ConfigError;
pub use hillfit_model::params::Config;

/// Parse a TOML config and validate it. Errors name the line (syntax, unknown or
/// mistyped keys) or the key (values out of range).
pub fn parse(text: &str) -> Result<Config, ConfigError> {
    let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string().trim().to_owned()))?;
    cfg.validate()?;
    Ok(cfg)
}
