//! A whole 40-target training run per policy, and the 1000-run, three-policy Figure 5
//! experiment on all cores.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use kohonav::experiment::{DEFAULT_STEP_CAP, ExperimentConfig, run_experiment};
use learners::training::train_run;
use learners::{PolicyKind, PolicyParams};
use sim_world::{RunSeeds, WorldConfig};

fn training_run(c: &mut Criterion) {
    let world = WorldConfig::default();
    let params = PolicyParams::default();
    let mut group = c.benchmark_group("training_run");
    for kind in PolicyKind::ALL {
        let mut run = 0u64;
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                // A different world each iteration: the median is over typical runs.
                run += 1;
                black_box(
                    train_run(
                        &world,
                        kind,
                        &params,
                        RunSeeds::new(1, run % 64),
                        DEFAULT_STEP_CAP,
                    )
                    .unwrap(),
                )
            })
        });
    }
    group.finish();
}

fn experiment_1000(c: &mut Criterion) {
    let config = ExperimentConfig::new(PolicyKind::ALL.to_vec(), 1000, 1);
    let mut group = c.benchmark_group("experiment");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(60))
        .warm_up_time(Duration::from_secs(1));
    group.bench_function("all_policies_1000_runs", |b| {
        b.iter(|| black_box(run_experiment(&config, &|| {}).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, training_run, experiment_1000);
criterion_main!(benches);
