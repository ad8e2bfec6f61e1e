//! hairloop-trajectory (being written).
