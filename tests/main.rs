//! The integration tests, one binary: each module is one area of behaviour, run against the
//! real MuJoCo, Mesa and the `simrun` binary (`CARGO_BIN_EXE_simrun`). OSMesa has a binary of
//! its own (`gl_osmesa.rs`): EGL and OSMesa cannot share a process under MuJoCo 2.2.

mod common;

mod arms;
mod browser;
mod cli;
mod closed_loop;
mod docs;
mod figures;
mod gl_egl;
mod hardening;
mod ik;
mod model;
mod outputs;
mod plant;
mod render;
mod slurm;
mod sweep;
mod tasks;
mod world;
