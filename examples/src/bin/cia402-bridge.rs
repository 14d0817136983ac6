//! `cia402-bridge`: a CiA 402 drive bridge in the plant's slot of a stack, here in front of a
//! simulated drive (`fjstack_examples::sim_device`). Start it as the stack's plant with an
//! emulated drive cut: `supervisor run --drive emulated --controller sme --config bridge.toml`
//! where bridge.toml says `[command] plant = ["/path/to/cia402-bridge"]`.

use fjstack_examples::bridge::{self, exit, Args};
use fjstack_examples::sim_device::SimDevice;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("cia402-bridge: {e}");
            ExitCode::from(exit::FAILURE)
        }
    }
}

fn run() -> Result<u8, String> {
    let args = Args::parse(std::env::args().skip(1))?;
    let text = std::fs::read_to_string(&args.config)
        .map_err(|e| format!("{}: {e}", args.config.display()))?;
    let config = match fjstack_contract::Config::from_toml(
        &text,
        &args.config.display().to_string(),
        None,
    ) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cia402-bridge: {e}");
            return Ok(exit::CONFIG);
        }
    };
    let mut device = SimDevice::new(&config);
    bridge::run(&args, &config, &mut device)
}
