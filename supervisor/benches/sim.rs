//! Wall time of one 4-s offline case per profile and per law (release build).
//! The real-time factor is 4 s divided by the reported time.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fjstack_contract::{Config, Controller, Profile};
use fjstack_supervisor::sim::run_case;

fn cases(c: &mut Criterion) {
    for profile in [Profile::Default, Profile::Paper] {
        let mut g = c.benchmark_group(format!("sim-4s-{}", profile.name()));
        g.sample_size(10);
        let config = Config::preset(profile)
            .with_stiffness(1e4)
            .expect("valid preset");
        let ticks = (config.sim.duration * f64::from(config.rates.switching)) as u64;
        g.throughput(Throughput::Elements(ticks));
        for ctrl in Controller::ALL {
            g.bench_function(ctrl.name(), |b| b.iter(|| run_case(&config, ctrl)));
        }
        g.finish();
    }
}

criterion_group!(benches, cases);
criterion_main!(benches);
