//! `rled-verify`: the sampled-data closed loop of the RB/RBL/RAL voltage laws and its L2
//! accounting (`‖z‖_T ≤ γ‖w‖_T + ε0`), and the Monte-Carlo and worst-case verification
//! built on [`simulate`] ([`mc`], [`worst`], [`report`]).

pub mod batching;
pub mod cmaes;
pub mod disturbance;
pub mod families;
pub mod first;
pub mod instances;
pub mod l2;
pub mod lanes;
pub mod lti;
pub mod margins;
pub mod mc;
pub mod refine;
pub mod report;
pub mod settings;
pub mod sim;
pub mod stats;
pub mod system;
pub mod tune;
pub mod verdict;
pub mod worst;

pub use disturbance::{Disturbance, DisturbanceSpec, Signal};
pub use families::{Deviation, Distribution, Family, MotorTolerance};
pub use instances::{Compiled, simulate, simulate_batch};
pub use lanes::Exec;
pub use lti::{Lti, LtiRun, hinf_norm, window_optimum};
pub use mc::{Progress, RowsKept, Silent, VerifySettings, run_samples, run_samples_with};
pub use report::{Probe, Report, SCHEMA_VERSION, Status};
pub use rled_synth::lanes::Level;
pub use settings::{
    DivergenceSettings, LoopOverride, MeasurementSettings, SimSettings, VelocityMeasurement,
};
pub use sim::{
    Dissipation, L2Figures, Outcome, Plant, PlantState, RunOptions, RunSummary, SteadyState, Trace,
    open_loop,
};
pub use system::{ArmSystem, Eval, EvalInput, FirstOrder, TestSystem, noise_seed};
pub use verdict::{finish, finish_with};
