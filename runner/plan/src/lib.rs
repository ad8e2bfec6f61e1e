//! hairloop-plan (being written).
