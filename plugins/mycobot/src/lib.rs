//! hairloop arm `mycobot` (being written).
