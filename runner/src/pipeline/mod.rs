//! The pipeline steps that are the same for every method live in their own crates —
//! perception (`runner/perceive`), planning (`runner/plan`), trajectories
//! (`runner/trajectory`) — and are glued to one iteration of the loop in `act`.

pub mod act;
