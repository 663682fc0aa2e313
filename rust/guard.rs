//! Running third-party code that may panic (parry's V-HACD and hull builders on odd meshes,
//! rapier's solver on a state that blew up) as a recoverable failure, without the default
//! hook's message and backtrace on stderr for every drop that failed.

use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

static INSTALL: Once = Once::new();

/// Runs `f`; a panic inside it becomes `None` and is not printed. Panics elsewhere, on any
/// thread, still reach the previously installed hook.
pub fn catch_quietly<R>(f: impl FnOnce() -> R) -> Option<R> {
    INSTALL.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    r.ok()
}
