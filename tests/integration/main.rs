//! End-to-end tests of the `rled` binary and its library, in one test binary (one link of
//! the library instead of one per file). `common` holds what they share.

mod common;

mod arms;
mod bounds;
mod cli;
mod deployed;
mod deviation;
mod errors;
mod fuzz_scenario;
mod hardening;
mod lanes;
mod layers;
mod links;
mod lti;
mod plans;
mod reproduce;
mod search_active;
mod tune;
mod verify;
