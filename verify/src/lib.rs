//! `rled-verify`: the sampled-data closed loop of the RB/RBL/RAL voltage laws and its L2
//! accounting (`‖z‖_T ≤ γ‖w‖_T + ε0`). The Monte-Carlo and worst-case parts build on
//! [`sim::simulate`].

pub mod disturbance;
pub mod mc;
pub mod settings;
pub mod sim;

pub use disturbance::{Disturbance, DisturbanceSpec};
pub use mc::VerifySettings;
pub use settings::{DivergenceSettings, MeasurementSettings, SimSettings, VelocityMeasurement};
pub use sim::{
    Dissipation, L2Figures, Outcome, Plant, PlantState, RunOptions, RunSummary, SteadyState, Trace,
    simulate,
};
