//! A job computes on its worker's threads only (`relnav worker --threads N`, a sweep's
//! `requires: {cpus}`): no kernel of it may fall back to rayon's global pool.
//!
//! A process of its own, so that nothing else can have started the global pool: if
//! `build_global` still succeeds after the jobs, none of them used it.

use relnav_worker::job::{JobContext, Registry};
use serde_json::{Value, json};

/// Runs `config` of `kind` on a one-thread context.
fn run_on_one_thread(registry: &Registry, kind: &str, config: Value) {
    let kind = registry.get(kind).expect("a standard kind");
    let prepared = kind.prepare(&config).expect("a valid config");
    kind.run(&prepared.canonical, &JobContext::local_with_threads(0, 1)).expect("runs");
}

#[test]
fn training_jobs_leave_rayons_global_pool_unstarted() {
    let registry = Registry::standard();
    // A small warm start with one DAgger round, two updates (with minibatches of two
    // parts each), a validation after each and a short evaluation: the cloning, the
    // network's forward, backward and Adam, the forecasts and the simulator all run.
    let nav = json!({
        "policy": "compact",
        "forecast": { "kind": "constant_velocity" },
        "ppo": { "n_envs": 4, "n_steps": 8, "epochs": 1 },
        "train": { "total_env_steps": 64, "eval_episodes": 2, "select": { "every": 1, "episodes": 1 } },
        "warm_start": { "demo_env_steps": 32, "dagger_rounds": 1, "epochs": 1 },
    });
    run_on_one_thread(&registry, "nav.train", nav);
    // Crowds it generates itself, one epoch, the sampling scale picked on validation,
    // the test scores at K and K = 1.
    let predict = json!({
        "dataset": { "name": "synthetic", "obs_len": 4, "pred_len": 4 },
        "generate": { "crowd": { "train_cases": 2, "val_cases": 1, "test_cases": 1, "steps_per_case": 40 } },
        "model": { "preset": "full", "hidden": 16, "gru_hidden": 16 },
        "train": { "epochs": 1, "warmup_epochs": 1, "batch_size": 8 },
        "eval": { "samples": 3 },
    });
    run_on_one_thread(&registry, "predict.train", predict);
    assert!(
        rayon::ThreadPoolBuilder::new().build_global().is_ok(),
        "a job started rayon's global pool: some of its work ran outside its context's one-thread pool"
    );
}
