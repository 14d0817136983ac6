//! The plant on wall-clock time: it integrates to the present, takes each command at the
//! instant it was published (its `stamp_ns`, the moment a real inverter could have latched it),
//! and models the drive's watchdog inside the integration on those instants, so that a stall
//! of the plant process itself (a host stall, a preemption) neither delays the actuation nor
//! counts as controller silence. The plant may therefore sleep between its ticks and collect
//! the commands afterwards: the emulated physics is the same as if it had watched.

use fjstack_contract::messages::{hist, Header, RoleId, SwitchCommand};
use fjstack_plant::PlantRole;
use fjstack_runtime::stats::Timers;

/// Commands that can wait for the next tick: with the paper profile (40 kHz switching, 20 kHz
/// sensor rate) two arrive per plant period.
const PENDING: usize = 4;

/// Longest stretch of emulated time integrated in one go (ns). A plant process that was
/// stopped for longer (a SIGSTOP, a debugger) would otherwise spend seconds of CPU catching
/// up in one cycle; beyond this bound, which is above the host stalls of the development VM
/// (up to 82 ms), the emulated time is dropped and counted.
pub const MAX_CATCH_UP_NS: u64 = 250_000_000;

/// Watchdog trips whose instants are kept (the count goes on beyond).
const TRIP_LOG: usize = 100_000;

/// The emulated drive and robot between two sensor deadlines.
pub struct LivePlant {
    /// The plant and its switch states in force.
    pub plant: PlantRole,
    /// Longest RK4 step (s).
    h_max: f64,
    /// Watchdog timeout (ns); 0 = off.
    watchdog_ns: u64,
    /// The PWM period grid (ns): its origin, and its period (the switching period). New duty
    /// cycles take effect at the next period boundary, as an inverter's shadow registers
    /// latch them; switch states act at once.
    grid: (u64, u64),
    /// Time the state is at (ns, CLOCK_MONOTONIC).
    pub last_ns: u64,
    last_cmd_ns: u64,
    last_seq: u64,
    tripped: bool,
    /// Watchdog trips so far.
    pub trips: u64,
    /// CLOCK_MONOTONIC instants of the first [`TRIP_LOG`] trips (ns).
    pub trip_ns: Vec<u64>,
    /// Emulated time dropped after stalls longer than [`MAX_CATCH_UP_NS`] (ns).
    pub lost_ns: u64,
    /// Trips the plant caused itself: the next command had been published before the trip
    /// instant, so the controller was not silent; the plant took it late.
    pub own_trips: u64,
    /// Instant of the latest trip (ns).
    last_trip_ns: u64,
    /// The command in force (its legs opened by a trip), for the recorder.
    pub in_force: SwitchCommand,
    last_origin_ns: u64,
    last_input_ns: u64,
    /// Commands seen since the last tick, with the instant each takes effect (ns), applied in
    /// order at the next tick: the emulation acts at each publication instant, but the
    /// integration up to it is not done in the spin, where it would make the plant late for
    /// its own deadline.
    pending: [(SwitchCommand, u64); PENDING],
    n_pending: usize,
}

impl LivePlant {
    /// `plant` at `start_ns`, integrated in steps of at most `h_max` s, with the watchdog
    /// opening every switch `watchdog_ns` after the last command.
    pub fn new(
        plant: PlantRole,
        start_ns: u64,
        h_max: f64,
        watchdog_ns: u64,
        switching_ns: u64,
    ) -> Self {
        let open = SwitchCommand {
            header: Header::new(RoleId::Plant, 0, 0, Default::default(), Default::default()),
            legs: [[0; 3]; 2],
            modulation: fjstack_contract::messages::modulation::LEGS,
            _pad: 0,
            tau_d_in: [0.0; 2],
            tau_ref: [0.0; 2],
            i_q_ref: [0.0; 2],
            duty: [[0.0; 3]; 2],
        };
        Self {
            plant,
            h_max,
            watchdog_ns,
            grid: (start_ns, switching_ns.max(1)),
            last_ns: start_ns,
            last_cmd_ns: start_ns,
            last_seq: 0,
            tripped: false,
            trips: 0,
            trip_ns: Vec::with_capacity(TRIP_LOG),
            lost_ns: 0,
            own_trips: 0,
            last_trip_ns: 0,
            in_force: open,
            last_origin_ns: 0,
            last_input_ns: 0,
            pending: [(open, 0); PENDING],
            n_pending: 0,
        }
    }

    /// Integrates up to `now` with the switch states in force, tripping the watchdog at the
    /// instant it would have fired; at most [`MAX_CATCH_UP_NS`] of emulated time at once.
    pub fn integrate_to(&mut self, now: u64) {
        if now <= self.last_ns {
            return;
        }
        let reach = now.min(self.last_ns + MAX_CATCH_UP_NS);
        // The watchdog arms with the first command: before it the inverters are open anyway.
        // A command waiting for its PWM boundary has been heard: it feeds the watchdog, if it
        // came before the watchdog ran out.
        let armed = self.last_seq != 0;
        let mut heard = self.last_cmd_ns;
        for (c, at) in &self.pending[..self.n_pending] {
            let stamp = if c.header.stamp_ns == 0 {
                *at
            } else {
                c.header.stamp_ns
            };
            if stamp > heard + self.watchdog_ns {
                break;
            }
            heard = heard.max(stamp);
        }
        if armed && self.watchdog_ns > 0 && !self.tripped && now > heard + self.watchdog_ns {
            let trip_at = (heard + self.watchdog_ns).max(self.last_ns);
            self.advance_to(trip_at.min(reach));
            self.plant.open_all();
            self.in_force.legs = [[0; 3]; 2];
            self.in_force.modulation = fjstack_contract::messages::modulation::LEGS;
            self.tripped = true;
            self.trips += 1;
            self.last_trip_ns = trip_at;
            if self.trip_ns.len() < self.trip_ns.capacity() {
                self.trip_ns.push(trip_at);
            }
        }
        self.advance_to(reach);
        if reach < now {
            self.lost_ns += now - reach;
            self.last_ns = now;
        }
    }

    fn advance_to(&mut self, t: u64) {
        if t > self.last_ns {
            self.plant
                .advance_by((t - self.last_ns) as f64 * 1e-9, self.h_max);
            self.last_ns = t;
        }
    }

    /// Notes a fresh command received at `now` (ns, read after the receive; applied by
    /// [`Self::apply_pending`]). It takes effect at its publication stamp, or at the state's
    /// time if the plant has integrated past it already (the plant cannot rewind), never after
    /// `now`. Records the command's hop to the plant and the cascade latency at actuation: the
    /// age of the sample behind the torque setpoint, and of the sample the innermost loop used,
    /// at the instant the command acts.
    pub fn arrive(&mut self, c: SwitchCommand, now: u64, timers: &mut Timers) {
        let (seen, after) = match self.n_pending {
            0 => (self.last_seq, self.last_ns),
            n => (self.pending[n - 1].0.header.seq, self.pending[n - 1].1),
        };
        if c.header.seq == seen {
            return;
        }
        let stamp = c.header.stamp_ns;
        let mut at = if stamp == 0 { now } else { stamp.min(now) }.max(after);
        if c.modulation == fjstack_contract::messages::modulation::PWM {
            let (origin, ts) = self.grid;
            at = origin + (at.saturating_sub(origin)).div_ceil(ts) * ts;
        }
        timers.record(hist::HOP_UPSTREAM, now.saturating_sub(stamp));
        // The first actuation behind each new sample: how long a new measurement takes to
        // reach the inverter through the cascade.
        let (origin, input) = (c.header.origin.stamp_ns, c.header.input.stamp_ns);
        if origin > 0 && origin != self.last_origin_ns {
            timers.record(hist::CASCADE_POSITION, at.saturating_sub(origin));
            self.last_origin_ns = origin;
        }
        if input > 0 && input != self.last_input_ns {
            timers.record(hist::CASCADE_INNER, at.saturating_sub(input));
            self.last_input_ns = input;
        }
        if self.n_pending == PENDING {
            // More commands than a period should see: catch up now rather than drop one.
            self.apply_pending();
        }
        self.pending[self.n_pending] = (c, at);
        self.n_pending += 1;
    }

    /// Applies the pending commands in order, each at its instant; the watchdog counts from
    /// the command's publication, so a plant that took it late does not trip on it.
    pub fn apply_pending(&mut self) {
        self.apply_due(u64::MAX);
    }

    /// Applies the pending commands due by `now` (ns), in order, each at its instant; duty
    /// cycles waiting for the next PWM boundary after `now` stay pending.
    pub fn apply_due(&mut self, now: u64) {
        let due = self.pending[..self.n_pending]
            .iter()
            .take_while(|(_, at)| *at <= now)
            .count();
        for i in 0..due {
            let (c, at) = self.pending[i];
            self.integrate_to(at);
            // A command stamped before the trip it ends was there in time: the trip was the
            // plant's own lateness, not the controller's silence.
            if self.tripped && c.header.stamp_ns > 0 && c.header.stamp_ns < self.last_trip_ns {
                self.own_trips += 1;
            }
            self.last_seq = c.header.seq;
            self.plant.command(&c);
            self.in_force = c;
            self.last_cmd_ns = match c.header.stamp_ns {
                0 => at,
                stamp => stamp.min(at),
            };
            self.tripped = false;
        }
        self.pending.copy_within(due..self.n_pending, 0);
        self.n_pending -= due;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fjstack_contract::{Config, Profile};
    use fjstack_plant::Plant;

    const US: u64 = 1_000;
    const T0: u64 = 1_000_000_000;

    fn live() -> LivePlant {
        let c = Config::preset(Profile::Default);
        let plant = PlantRole::new(
            Plant::new(c.plant, [0.02, 1.35]),
            1.0 / f64::from(c.rates.switching),
        );
        // Watchdog: 2 switching periods of 50 us.
        LivePlant::new(plant, T0, 12.5e-6, 100 * US, 50 * US)
    }

    fn cmd(seq: u64, legs: i8) -> SwitchCommand {
        SwitchCommand {
            header: Header::new(
                RoleId::Current,
                seq,
                0,
                Default::default(),
                Default::default(),
            ),
            legs: [[legs, -legs, 0]; 2],
            modulation: fjstack_contract::messages::modulation::LEGS,
            _pad: 0,
            tau_d_in: [0.0; 2],
            tau_ref: [0.0; 2],
            i_q_ref: [0.0; 2],
            duty: [[0.0; 3]; 2],
        }
    }

    #[test]
    fn commands_apply_at_their_arrival_and_the_watchdog_opens_after_silence() {
        let mut l = live();
        let mut timers = Timers::new();
        // Unarmed until the first command: a long silence trips nothing.
        l.integrate_to(T0 + 500 * US);
        assert_eq!(l.trips, 0);
        l.arrive(cmd(1, 1), T0 + 510 * US, &mut timers);
        l.arrive(cmd(1, 1), T0 + 520 * US, &mut timers);
        l.apply_pending();
        assert_eq!(
            l.last_ns,
            T0 + 510 * US,
            "integrated to the arrival instant"
        );
        assert_eq!(l.in_force.legs[0], [1, -1, 0]);
        // Fresh commands every 50 us keep it closed.
        for k in 1..5u64 {
            l.arrive(cmd(1 + k, 1), T0 + (510 + 50 * k) * US, &mut timers);
            l.apply_pending();
            l.integrate_to(T0 + (530 + 50 * k) * US);
        }
        assert_eq!(l.trips, 0);
        // Then silence: the trip comes exactly 100 us after the last command, which came at 710 us.
        l.integrate_to(T0 + 1_000 * US);
        assert_eq!(l.trips, 1);
        assert_eq!(l.trip_ns, vec![T0 + 810 * US]);
        assert_eq!(l.in_force.legs, [[0; 3]; 2]);
        // It trips once per silence, and a new command re-arms it.
        l.integrate_to(T0 + 2_000 * US);
        assert_eq!(l.trips, 1);
        l.arrive(cmd(9, -1), T0 + 2_010 * US, &mut timers);
        l.apply_pending();
        l.integrate_to(T0 + 2_500 * US);
        assert_eq!((l.trips, l.trip_ns.len()), (2, 2));
        assert_eq!(l.trip_ns[1], T0 + 2_110 * US);
    }

    /// A plant that looks only at its tick (it slept, or was preempted) applies each command
    /// at its publication stamp: no trip from its own lateness, and the actuation is dated by
    /// the stamp.
    #[test]
    fn commands_act_at_their_stamp_whenever_the_plant_sees_them() {
        let mut l = live();
        let mut timers = Timers::new();
        let stamped = |seq, legs, at_us: u64| {
            let mut c = cmd(seq, legs);
            c.header.stamp_ns = T0 + at_us * US;
            c.header.input.stamp_ns = T0 + (at_us - 2) * US;
            c
        };
        l.arrive(stamped(1, 1, 10), T0 + 10 * US, &mut timers);
        l.apply_pending();
        l.integrate_to(T0 + 50 * US);
        // Three commands 50 us apart, all seen only at 190 us: each acts at its stamp and the
        // 140-us gap in the plant's looking is no silence of the controller.
        for (k, at) in [(2, 60), (3, 110), (4, 160)] {
            l.arrive(stamped(k, -1, at), T0 + 190 * US, &mut timers);
            assert_eq!(l.pending[l.n_pending - 1].1, T0 + at * US);
        }
        l.apply_pending();
        assert_eq!(l.last_ns, T0 + 160 * US, "integrated to the last stamp");
        l.integrate_to(T0 + 200 * US);
        assert_eq!((l.trips, l.own_trips), (0, 0));
        assert_eq!(l.in_force.legs[0], [-1, 1, 0]);
        // The watchdog counts from the last stamp (160 us), not from when it was seen.
        l.integrate_to(T0 + 300 * US);
        assert_eq!(l.trip_ns, vec![T0 + 260 * US]);
        // A stamp after the receipt (another clock) acts at the receipt; one the plant has
        // integrated past acts at the state's time.
        let mut f = stamped(5, 1, 400);
        f.header.stamp_ns = T0 + 900 * US;
        l.arrive(f, T0 + 320 * US, &mut timers);
        assert_eq!(l.pending[0].1, T0 + 320 * US);
        l.apply_pending();
        l.arrive(stamped(6, 1, 310), T0 + 330 * US, &mut timers);
        assert_eq!(l.pending[0].1, T0 + 320 * US, "not before the state's time");
        // The inner cascade latency is the actuation instant - input stamp: 2 us for the four
        // commands acting at their stamp, 12 us for the one acting at the state's time.
        let inner = timers.h[hist::CASCADE_INNER].summary();
        assert_eq!(inner.count, 6);
        assert!((1_990..=2_010).contains(&inner.p50), "{inner:?}");
        assert!((11_990..=12_010).contains(&inner.max), "{inner:?}");
    }

    /// A trip whose next command was published before it is the plant's own lateness.
    #[test]
    fn trips_the_plant_caused_itself_are_counted_apart() {
        let mut l = live();
        let mut timers = Timers::new();
        l.arrive(cmd(1, 1), T0, &mut timers);
        l.apply_pending();
        // The plant looks again only 300 us later: the trip fell at 100 us, but the command
        // it found was published at 50 us.
        l.integrate_to(T0 + 300 * US);
        let mut late = cmd(2, 1);
        late.header.stamp_ns = T0 + 50 * US;
        l.arrive(late, T0 + 300 * US, &mut timers);
        l.apply_pending();
        assert_eq!((l.trips, l.own_trips), (1, 1));
        // A real silence: the next command is stamped after the trip.
        l.integrate_to(T0 + 600 * US);
        let mut fresh = cmd(3, 1);
        fresh.header.stamp_ns = T0 + 590 * US;
        l.arrive(fresh, T0 + 600 * US, &mut timers);
        l.apply_pending();
        assert_eq!((l.trips, l.own_trips), (2, 1));
    }

    #[test]
    fn a_stall_longer_than_the_catch_up_bound_drops_emulated_time() {
        let mut l = live();
        let mut timers = Timers::new();
        l.arrive(cmd(1, 1), T0, &mut timers);
        l.apply_pending();
        // A one-second stop of the plant process: 250 ms are emulated, the rest dropped.
        l.integrate_to(T0 + 1_000_000 * US);
        assert_eq!(l.last_ns, T0 + 1_000_000 * US);
        assert_eq!(l.lost_ns, 750_000 * US);
        assert_eq!(l.trips, 1);
        assert_eq!(l.trip_ns, vec![T0 + 100 * US]);
    }

    /// Duty cycles wait for the next boundary of the PWM grid (every 50 us from T0), as an
    /// inverter's shadow registers latch them; a command waiting there feeds the watchdog.
    #[test]
    fn duty_cycles_take_effect_at_the_next_pwm_boundary() {
        let mut l = live();
        let mut timers = Timers::new();
        let pwm = |seq: u64, stamp_us: u64| {
            let mut c = cmd(seq, 0);
            c.modulation = fjstack_contract::messages::modulation::PWM;
            c.duty = [[0.7, 0.3, 0.5]; 2];
            c.header.stamp_ns = T0 + stamp_us * US;
            c
        };
        l.arrive(pwm(1, 10), T0 + 12 * US, &mut timers);
        assert_eq!(
            l.pending[0].1,
            T0 + 50 * US,
            "latched at the boundary after its stamp"
        );
        l.apply_due(T0 + 40 * US);
        assert_eq!(l.n_pending, 1, "not yet due");
        l.apply_due(T0 + 60 * US);
        assert_eq!((l.n_pending, l.last_ns), (0, T0 + 50 * US));
        // Published at 105 us (within the watchdog's 100 us of the first, stamped 10 us), due
        // at 150 us: at 205 us the watchdog has not run out, since the command was heard at
        // 105 us though it acts only from 150 us.
        l.arrive(pwm(2, 105), T0 + 106 * US, &mut timers);
        l.integrate_to(T0 + 145 * US);
        l.apply_due(T0 + 145 * US);
        l.integrate_to(T0 + 205 * US);
        assert_eq!(l.trips, 0);
        l.apply_due(T0 + 205 * US);
        assert_eq!(
            l.in_force.modulation,
            fjstack_contract::messages::modulation::PWM
        );
        // Silence from 105 us on: the trip at 205 us opens the inverters and ends the PWM.
        l.integrate_to(T0 + 400 * US);
        assert_eq!(l.trip_ns, vec![T0 + 205 * US]);
        assert_eq!(
            l.in_force.modulation,
            fjstack_contract::messages::modulation::LEGS
        );
        assert!(l.plant.legs().iter().all(|j| j.is_open()));
        // A command heard only after the watchdog ran out does not undo the trip.
        l.arrive(pwm(3, 480), T0 + 481 * US, &mut timers);
        l.integrate_to(T0 + 600 * US);
        assert_eq!(l.trips, 1, "re-armed only when applied");
        l.arrive(pwm(4, 700), T0 + 701 * US, &mut timers);
        l.apply_due(T0 + 701 * US);
        l.integrate_to(T0 + 760 * US);
        assert_eq!(l.trips, 2, "the silence from 480 us to 700 us tripped it");
    }
}
