//! `relnav`: the one user-facing binary: coordinator, worker, sweep submission,
//! status, result tables, the quickstart and the benchmarks.
//!
//! `main` sets up logging and the async runtime; [`cli`] parses and runs the commands.

mod cli;

use std::process::ExitCode;

use clap::Parser;
use relnav_server::terminal::printable;

// burn-flex allocates and frees large tensors every step; mimalloc reuses that memory
// instead of glibc's mmap/munmap and page faults (STACK.md: 10-35 % of a training step).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay`: the 16th `mi_option_e` of mimalloc.h (v2 and
/// v3); libmimalloc-sys names no constant for it. A test checks its v3 default (1000 ms).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Keeps freed memory mapped instead of returning it to the OS a second later: every
/// training step and Predict call frees and reallocates the same large tensors, and
/// re-faulting them (the kernel zeroing pages) cost 10 % of a step. The process keeps
/// its peak memory instead (measured: `relnav bench serve` p50 270 -> 218 ms).
fn keep_freed_memory() {
    // SAFETY: mi_option_set is not thread safe; this runs first thing in main, before
    // any other thread of this process exists.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = cli::Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RELNAV_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(cli::default_log_filter(&cli.command))),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(runtime) => runtime,
        Err(err) => {
            eprintln!("relnav: cannot start the async runtime: {err}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(cli::dispatch(cli.command)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("relnav: {}", printable(&format!("{err:#}")));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_purge_delay_option_is_the_one_mimalloc_documents() {
        // Its neighbours' defaults differ (eager_commit_delay 1, use_numa_nodes 0), so a
        // renumbered header would show here (mimalloc v3's options.c: purge_delay 1000). The test binary never calls main.
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
            assert_eq!(unsafe { libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) }, 1000);
        }
    }
}
