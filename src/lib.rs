//! # rov-thrust-allocator
//!
//! Thrust allocation for remotely operated vehicles, after J. Garus, *Optimization of Thrust
//! Allocation for Remotely Operated Vehicle*: given the wrench τ an autopilot asks for, find
//! thruster forces f with **τ = T f** within each thruster's limits, and say honestly what was
//! achieved when the limits do not allow it.
//!
//! * **Wrench order and units.** `[surge, sway, heave, roll, pitch, yaw]` =
//!   `[Fx, Fy, Fz, Mx, My, Mz]` in N and N·m, in the body frame, moments about the centre of
//!   gravity. A configuration controls any subset of these DOFs (the rows of T).
//! * **Frame.** Positions and directions are given in the same body frame as the wrench. ROS
//!   (REP 103) uses `base_link` x forward, y left, z up; marine FRD (x forward, y starboard,
//!   z down, as in the paper) works the same as long as the file and the wrench agree.
//! * **Thrust.** fᵢ in N along thruster i's unit axis uᵢ; column i of T is `[uᵢ; rᵢ × uᵢ]`.
//!
//! Layers, lowest first; a module imports only its own layer's submodules and lower layers
//! (`tests/architecture.rs` checks it, and that no two modules import each other):
//!
//! 1. [`params`]: literal ROS parameters (values, flat maps, params-file YAML with rcl's
//!    section matching);
//! 2. [`dof`]: the degrees of freedom of a wrench;
//! 3. [`geometry`] (mountings → T, rank and controllability), [`urdf`] (the robot
//!    description: thruster joints and their axes by forward kinematics), [`thruster`]
//!    (thrust → command curves; measured curves at supply voltages, with currents) and
//!    [`battery`] (the supply voltage from `supply_voltage` and battery readings);
//! 4. [`config`]: parameters → validated [`config::Config`];
//! 5. [`alloc`]: the allocators, built once per configuration, called per tick;
//! 6. [`plot`]: pictures (SVG / PNG): the attainable set, the thruster layout, time series;
//! 7. [`replay`]: a recorded bag's wrenches through the allocators (bag reading, CDR, the
//!    per-method statistics, a written MCAP bag of the node's outputs);
//! 8. [`cli`] (the offline commands) and `ros` (the ROS 2 node, feature `node`).
//!
//! The binary, `src/main.rs`, is thin: arguments → the node or an offline command, errors
//! printed once. Beside the code: `params/` (shipped vehicles), `urdf/` (their robot
//! descriptions), `msgs/` (the interface package `rov_thrust_allocator_msgs`; `ros`'s
//! message mirrors are checked against it), `launch/`, `package.xml` (the ROS 2 package,
//! `ament_cargo`), `docs/` (the user documentation; its parameter reference comes from
//! [`config::docs`] through [`cli::docs`]) and `tests/` (the tiers beyond the unit tests,
//! `tests/run.sh` runs them all).

pub mod alloc;
pub mod battery;
pub mod cli;
pub mod config;
pub mod dof;
pub mod geometry;
pub mod params;
pub mod plot;
pub mod replay;
pub mod thruster;
pub mod urdf;

#[cfg(feature = "node")]
pub mod ros;

pub use alloc::{AllocError, Allocation, Allocator, Status};
pub use config::{Config, ConfigError, Method, SaturationPolicy};
pub use dof::Dof;
