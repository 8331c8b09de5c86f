//! `rled-bounds`: the constants ζ, ξ and λmax the laws need, computed from the model.

pub mod settings;

pub use settings::BoundsSettings;
