//! Seeded parameter initialisation for the predictor (Section IV) and the navigator (Section V).
//! burn's flex backend keeps one process-wide RNG, so seeding it and drawing from it run under one lock.

use std::sync::Mutex;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};

static INIT: Mutex<()> = Mutex::new(());

/// Seeds `device` with `seed` and runs `init` (which draws the parameters) with no other
/// seeded initialisation in between, so concurrent runs cannot change each other's draws.
/// burn initialises parameters lazily, at their first use; they are all drawn here, under
/// the lock, in the module's field order.
/// Unseeded draws elsewhere in the process (tests' random tensors) are not held off: a
/// worker runs one job at a time, and tests compare runs from one stored network.
pub fn seeded<M: Module>(device: &Device, seed: u64, init: impl FnOnce() -> M) -> M {
    // A panic inside another initialisation leaves nothing half-done that matters here.
    let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    materialised(init())
}

/// `module` with every lazily initialised parameter drawn (in field order); a no-op for
/// drawn ones. Replicas of a module made before this would each draw their own values.
pub fn materialised<M: Module>(module: M) -> M {
    struct Draw;
    impl ModuleVisitor for Draw {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Draw);
    module
}
