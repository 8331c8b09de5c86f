//! rled-verify's integration tests, one test binary: `cargo test --release -p rled-verify
//! --test integration`, and one module's tests with its path as the filter (`--
//! calibration::`). One binary compiles the simulator for the paper's arm once: as
//! separate binaries, `lanes` and `search` each took about ten minutes of CI's build to
//! compile the same lanes.

mod calibration;
mod closed_loop;
mod energy;
mod lanes;
mod linear;
mod margins;
mod measurement;
mod search;
mod tune;
