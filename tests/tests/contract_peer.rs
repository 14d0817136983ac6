//! A current loop written from docs/CONTRACT.md alone, with none of our role code: it joins
//! a lockstep stack started with `--external current-loop`, follows the lifecycle and the tick
//! protocol, and sends corrupt switch commands now and then. The run must complete, the plant
//! must refuse exactly the corrupt commands, and nothing may be left behind.

use fjstack_contract::messages::{
    services, Control, ControlCommand, Header, RoleId, RoleStats, SensorSample, SwitchCommand,
};
use fjstack_runtime::ports::{self, Stack};
use fjstack_tests::{assert_clean, bin, read_json, stack_id, wait_child, wait_until, Scratch};
use std::process::{Command, Stdio};
use std::time::Duration;

fn stats(seq: u64, cycles: u64, last: bool) -> RoleStats {
    let mut s = RoleStats::new(RoleId::Current);
    s.header.seq = seq;
    s.cycles = cycles;
    s.last = u32::from(last);
    s.end = u32::from(last);
    s
}

/// Runs the peer until the supervisor says stop; returns (cycles, corrupt commands sent).
fn peer(id: &str) -> (u64, u64) {
    let stack = Stack::join(id, "current-loop").expect("join the stack");
    let sensors = stack.subscriber::<SensorSample>(services::SENSORS).unwrap();
    let commands = stack
        .publisher::<SwitchCommand>(services::SWITCH_COMMAND)
        .unwrap();
    let control = stack.subscriber::<Control>(services::CONTROL).unwrap();
    let stats_pub = stack
        .publisher::<RoleStats>(&format!("{}/current-loop", services::STATS))
        .unwrap();
    let tick = stack
        .listener(&format!("{}/current-loop", services::TICK))
        .unwrap();
    let done = stack.notifier(services::DONE).unwrap();
    let command = |c: &Control| ControlCommand::from_wire(c.command);
    // 1. Announce. 2. Wait for run.
    ports::publish(&stats_pub, stats(1, 0, false)).unwrap();
    wait_until(
        "the run command",
        Duration::from_secs(30),
        || match ports::latest(&control).unwrap().and_then(|c| command(&c)) {
            Some(ControlCommand::Run) => true,
            Some(other) => panic!("told {other:?} before run"),
            None => false,
        },
    );
    // 3. One cycle per tick event: this tick's sample in, a switch command for it out.
    let (mut cycles, mut corrupt) = (0u64, 0u64);
    loop {
        if ports::wait_events(&tick, Duration::from_millis(20)).unwrap() != 0 {
            let s = ports::latest(&sensors).unwrap().expect("a sensor sample");
            cycles += 1;
            let mut c = SwitchCommand {
                header: Header::new(
                    RoleId::Current,
                    cycles,
                    s.header.tick,
                    s.header.as_sample(),
                    s.header.origin,
                ),
                legs: [[0; 3]; 2],
                modulation: fjstack_contract::messages::modulation::LEGS,
                _pad: 0,
                tau_d_in: [0.0; 2],
                tau_ref: [0.0; 2],
                i_q_ref: [0.0; 2],
                duty: [[0.0; 3]; 2],
            };
            if cycles % 7 == 0 {
                c.header.protocol = 99;
                corrupt += 1;
            } else if cycles % 11 == 0 {
                c.legs[1][2] = 5;
                corrupt += 1;
            }
            ports::publish_stamped(&commands, c).unwrap();
            ports::notify(&done, RoleId::Current as usize).unwrap();
        }
        // 4. Stop: final statistics, then leave.
        if let Some(ControlCommand::Stop | ControlCommand::SafeState) =
            ports::latest(&control).unwrap().and_then(|c| command(&c))
        {
            break;
        }
    }
    ports::publish(&stats_pub, stats(2, cycles, true)).unwrap();
    (cycles, corrupt)
}

#[test]
fn a_peer_written_from_the_contract_runs_and_its_corrupt_commands_are_refused() {
    let dir = Scratch::new("peer");
    let id = stack_id("peer");
    let mut sup = Command::new(bin("supervisor"))
        .args(["run", "--clock", "lockstep", "--controller", "sme"])
        .args(["--duration", "0.2", "--external", "current-loop"])
        .args(["--out", &dir.arg("out"), "--stack-id", &id])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("supervisor starts");
    // The supervisor is up once it has written the external role's arguments.
    let args = dir.path().join("out/sme-k10000/current-loop.args");
    wait_until("the supervisor", Duration::from_secs(30), || args.exists());
    let (cycles, corrupt) = peer(&id);
    let status = wait_child(&mut sup, Duration::from_secs(60));
    assert!(status.success(), "supervisor exit {status}");
    // 0.2 s at 20 kHz: one command per base tick.
    assert_eq!(cycles, 4000);
    assert!(corrupt > 500, "{corrupt}");
    let r = read_json(&dir.path().join("out/report.json"));
    let roles = &r["cases"][0]["timing"]["roles"];
    assert_eq!(roles["plant"]["rejected_inputs"].as_u64(), Some(corrupt));
    assert_eq!(roles["current-loop"]["cycles"].as_u64(), Some(cycles));
    assert_eq!(roles["current-loop"]["final_sample"], true);
    assert_clean(&id);
}
