//! hairloop arm `dry-run` (being written).
