//! Seeded parameter initialisation for the predictor (Section IV) and the navigator (Section V).
//! burn's flex backend keeps one process-wide RNG, so seeding it and drawing from it run under one lock.

use std::sync::Mutex;

use burn::tensor::Device;

static INIT: Mutex<()> = Mutex::new(());

/// Seeds `device` with `seed` and runs `init` (which draws the parameters) with no other
/// seeded initialisation in between, so concurrent runs cannot change each other's draws.
/// Unseeded draws elsewhere in the process (tests' random tensors) are not held off: a
/// worker runs one job at a time, and tests compare runs from one stored network.
pub fn seeded<T>(device: &Device, seed: u64, init: impl FnOnce() -> T) -> T {
    // A panic inside another initialisation leaves nothing half-done that matters here.
    let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    init()
}
