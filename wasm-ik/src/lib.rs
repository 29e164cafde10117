//! wasm-ik: the analytic limb solver of manikin-web.
//!
//! `body` holds the joint table and ranges of motion, `limb` the solver and its inverse,
//! `skeleton` the whole-body solve (`bend` its torso bend for reach), `ffi` the only code that touches raw memory: plain
//! `extern "C"` functions over linear memory for the TypeScript wrapper.

pub mod abi_gen;
pub mod bend;
pub mod body;
pub mod ffi;
pub mod limb;
mod math;
pub mod pair;
pub mod skeleton;

pub use math::{twist_angle, wrap_angle};
