//! No code. This crate only pins dependency features for the packages colcon builds one at a
//! time (see its Cargo.toml).
