//! The range checks of the sections whose keys the parameter registry holds: each
//! registry key by its rule, then the keys that are not fitted and the rules between
//! keys.

use crate::error::{ConfigError, check};
use crate::params::{Activation, Muscle, Passive};
use crate::registry::{self, ModelParams};

impl Passive {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let p = ModelParams { passive: Some(self.clone()), ..ModelParams::default() };
        registry::check_section("passive", &p)
    }
}

impl Muscle {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        registry::check_section("muscle", &ModelParams { muscle: self.clone(), ..ModelParams::default() })?;
        // Keys that are not fitted, and the one rule between two keys.
        check("muscle.l0", self.l0, self.l0 > 0.0, "must be > 0")?;
        check("muscle.v_ecc_cap", self.v_ecc_cap, self.v_ecc_cap > 0.0, "must be > 0")?;
        check("muscle.act_min", self.act_min, self.act_min > 0.0 && self.act_min < 1.0, "must be in (0, 1)")?;
        check("muscle.s_h", self.s_h, self.s_h >= self.s_l, "must be >= muscle.s_l")
    }
}

impl Activation {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        registry::check_section("activation", &ModelParams { activation: self.clone(), ..ModelParams::default() })
    }
}
