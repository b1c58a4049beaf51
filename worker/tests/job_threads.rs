//! A job computes on its worker's threads only (`relnav worker --threads N`, a sweep's
//! `requires: {cpus}`): no kernel of it may fall back to rayon's global pool.
//!
//! A process of its own, so that nothing else can have started the global pool: if
//! `build_global` still succeeds after the job, the job never used it.

use relnav_worker::job::{JobContext, Registry};
use serde_json::json;

#[test]
fn nav_train_leaves_rayons_global_pool_unstarted() {
    let registry = Registry::standard();
    let kind = registry.get("nav.train").expect("nav.train is a standard kind");
    // Two updates (with minibatches of two parts each) and a short evaluation: the
    // network's forward, backward and Adam, the forecasts and the simulator all run.
    let config = json!({
        "policy": "compact",
        "forecast": { "kind": "constant_velocity" },
        "ppo": { "n_envs": 4, "n_steps": 8, "epochs": 1 },
        "train": { "total_env_steps": 64, "eval_episodes": 2 },
    });
    let prepared = kind.prepare(&config).expect("a valid config");
    let ctx = JobContext::local_with_threads(0, 1);
    kind.run(&prepared.canonical, &ctx).expect("trains and evaluates");
    assert!(
        rayon::ThreadPoolBuilder::new().build_global().is_ok(),
        "nav.train started rayon's global pool: some of its work ran outside its context's one-thread pool"
    );
}
