//! Physics checks of the plant: energy balance, the Lagrangian structure, step convergence.

use fjstack_contract::frames::LegState;
use fjstack_contract::params::{InitialCondition, PlantParams};
use fjstack_contract::JointLegs;
use fjstack_plant::{Plant, State};

fn lossless() -> PlantParams {
    PlantParams {
        resistance: 0.0,
        motor_damping: [0.0, 0.0],
        ..PlantParams::paper()
    }
}

fn moving_state() -> State {
    State {
        q: [0.3, 1.2],
        dq: [0.5, -0.8],
        theta: [0.31, 1.195],
        dtheta: [0.2, 0.4],
        i_d: [0.5, -0.3],
        i_q: [1.0, 2.0],
    }
}

/// With no resistance, no damping and the windings shorted (zero vector: no energy enters
/// from the DC link), mechanical plus magnetic energy is conserved: the back-EMF only moves
/// energy between the two. RK4's local error is O(h^5); over 1 s at h = 25 us with the
/// fastest mode near 200 rad/s (h w = 5e-3) the drift is expected around (h w)^4 ~ 1e-9
/// relative, so 1e-7 relative is a safe bound that still catches any wrong sign or factor.
#[test]
fn energy_is_conserved_without_losses() {
    let mut plant = Plant::with_state(lossless(), moving_state());
    let e0 = plant.energy();
    let zero = [JointLegs::ZERO; 2];
    let (mut worst, mut moved): (f64, f64) = (0.0, 0.0);
    for _ in 0..1000 {
        plant.advance(&zero, 1e-3, 40);
        worst = worst.max((plant.energy() - e0).abs());
        moved = moved.max((plant.state().q[0] - 0.3).abs());
    }
    assert!(worst / e0.abs() < 1e-7, "energy drift {worst} of {e0}");
    // The arm really moved (the shorted, lossless windings lock the rotors magnetically).
    assert!(moved > 5e-3, "{moved}");
}

/// Inverters open with zero current: the diodes block, no current flows, and the arm's
/// mechanical energy is conserved.
#[test]
fn open_inverter_with_zero_current_conserves_mechanical_energy() {
    let s = State {
        i_d: [0.0; 2],
        i_q: [0.0; 2],
        ..moving_state()
    };
    let mut plant = Plant::with_state(lossless(), s);
    let e0 = plant.energy();
    plant.advance(&[JointLegs::OPEN; 2], 1.0, 40_000);
    assert!(((plant.energy() - e0) / e0).abs() < 1e-7);
    assert_eq!(plant.state().i_q, [0.0, 0.0]);
}

/// Damping dissipates: with k_w > 0 (and R > 0) the stored energy never increases.
#[test]
fn energy_decreases_with_damping() {
    let p = PlantParams {
        motor_damping: [1.0, 1.0],
        ..PlantParams::paper()
    };
    let mut plant = Plant::with_state(p, moving_state());
    let mut last = plant.energy();
    let e0 = last;
    for _ in 0..500 {
        plant.advance(&[JointLegs::ZERO; 2], 1e-3, 40);
        let e = plant.energy();
        assert!(e <= last + 1e-9 * e0.abs(), "energy rose {last} -> {e}");
        last = e;
    }
    assert!(last < e0 - 1e-3, "energy did not decay: {e0} -> {last}");
}

/// The freewheeling model takes a current to zero through the diodes and keeps it there.
#[test]
fn open_inverter_extinguishes_current() {
    let mut plant = Plant::with_state(PlantParams::paper(), moving_state());
    plant.advance(&[JointLegs::OPEN; 2], 5e-3, 200);
    assert_eq!(plant.state().i_d, [0.0, 0.0]);
    assert_eq!(plant.state().i_q, [0.0, 0.0]);
}

/// A deterministic switch pattern: the active vector that pushes i_q towards `i_ref`, as a
/// bang-bang law would, but computed from the tick only so that the pattern is the same for
/// every step size.
fn pattern(k: u64) -> [JointLegs; 2] {
    use LegState::{High as H, Low as L};
    let states = [
        [H, L, L],
        [H, H, L],
        [L, H, L],
        [L, H, H],
        [L, L, H],
        [H, L, H],
        [L, L, L],
    ];
    let a = JointLegs(states[(k / 7 % 7) as usize]);
    let b = JointLegs(states[(k / 3 % 7) as usize]);
    [a, b]
}

fn response(nsub: u32) -> State {
    let q0 = [0.02025, 1.34898];
    let p = PlantParams {
        initial: InitialCondition::Equilibrium,
        ..PlantParams::paper()
    };
    let mut plant = Plant::new(p, q0);
    for k in 0..10_000 {
        plant.advance(&pattern(k), 50e-6, nsub);
    }
    *plant.state()
}

/// Halving the RK4 step changes a 0.5-s response by little, and the change shrinks as RK4's
/// fourth order predicts: the 2->4 difference is at least 8x smaller than the 1->2 one
/// (16x in theory), and absolutely below 1e-6 rad (1/1000 of the link errors we report).
#[test]
fn step_halving_converges() {
    let (x1, x2, x4) = (response(1), response(2), response(4));
    let diff = |a: &State, b: &State| {
        (0..2)
            .map(|j| (a.q[j] - b.q[j]).abs().max((a.theta[j] - b.theta[j]).abs()))
            .fold(0.0, f64::max)
    };
    let d12 = diff(&x1, &x2);
    let d24 = diff(&x2, &x4);
    assert!(d24 < 1e-6, "2 -> 4 substeps moved the angles by {d24} rad");
    assert!(
        d24 * 8.0 < d12,
        "no fourth-order convergence: {d12} then {d24}"
    );
    let di = (0..2)
        .map(|j| (x2.i_q[j] - x4.i_q[j]).abs())
        .fold(0.0, f64::max);
    assert!(di < 1e-3, "2 -> 4 substeps moved i_q by {di} A");
}

/// At the equilibrium start the arm does not move: gravity is held by the preloaded spring
/// and the motor torque balances the spring.
#[test]
fn equilibrium_start_is_at_rest() {
    let p = PlantParams {
        initial: InitialCondition::Equilibrium,
        ..PlantParams::paper()
    };
    let plant = Plant::new(p, [0.02025, 1.34898]);
    let s = plant.sense();
    let a = plant.dynamics().accelerations(plant.state());
    assert!(a.ddq.iter().all(|v| v.abs() < 1e-9), "{a:?}");
    assert!(a.ddtheta.iter().all(|v| v.abs() < 1e-9), "{a:?}");
    assert!(s.tau[0] > 25.0 && s.tau[0] < 32.0, "{:?}", s.tau);
}
