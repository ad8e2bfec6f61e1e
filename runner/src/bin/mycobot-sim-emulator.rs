//! `mycobot-sim-emulator`: the myCobot emulator with the simulated mannequin in front of it
//! (`tools/mycobot-sim`). Built here so that the runner's tests can start it.

fn main() -> std::process::ExitCode {
    hairloop_mycobot_sim::cli::main(std::env::args().skip(1).collect())
}
