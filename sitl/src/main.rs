//! `scanplan-sitl`: the loopback autopilot emulator binary.
fn main() -> std::process::ExitCode {
    eprintln!(
        "scanplan-sitl: the emulator is not built yet (see issue: loopback autopilot emulator)"
    );
    std::process::ExitCode::from(2)
}
