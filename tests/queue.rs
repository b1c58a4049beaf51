//! The queue's semantics on a fresh file-backed SQLite per test: one lease per
//! run under 16 concurrent claimers, fencing tokens, completion exactly once,
//! dedup, backoff and dead-lettering, dependencies, cancel, retry and priority.

mod support;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use relnav_server::queue::{
    Failure, Offer, Queue, QueueError, QueueSettings, RunDetail, RunFilter, RunStatus, SeriesFilter, WorkerInfo,
};
use relnav_server::sweep::SweepSpec;
use relnav_worker::job::JobOutput;
use sqlx::Row;
use support::{queue, spec};
use tokio::sync::Mutex;

fn output(value: f64) -> JobOutput {
    let mut output = JobOutput::default();
    output.metrics.insert("value".into(), value);
    output
}

fn retryable(error: &str) -> Failure {
    Failure { error: error.into(), retryable: true, cancelled: false }
}

async fn worker(queue: &Queue) -> String {
    queue.register_worker(&WorkerInfo::on_host("test", 2, "test", &["test.sleep"])).await.unwrap()
}

async fn status(queue: &Queue, run_id: i64) -> RunStatus {
    queue.run(run_id).await.unwrap().run.status
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sixteen_claimers_lease_each_run_once() {
    let (queue, _dir) = queue().await;
    let values: Vec<String> = (0..48).map(|v| v.to_string()).collect();
    let submitted = queue
        .submit(&spec(&format!("name: many\nkind: test.sleep\ngrid: {{ value: [{}] }}", values.join(","))))
        .await
        .unwrap();
    assert_eq!(submitted.run_ids.len(), 48);
    let claimed: Arc<Mutex<HashMap<i64, u32>>> = Arc::default();
    let mut tasks = Vec::new();
    for _ in 0..16 {
        let queue = queue.clone();
        let claimed = claimed.clone();
        let worker_id = worker(&queue).await;
        tasks.push(tokio::spawn(async move {
            while let Some(lease) = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap() {
                *claimed.lock().await.entry(lease.run_id).or_default() += 1;
                queue.heartbeat(lease.run_id, &lease.token, None, 0.5).await.unwrap();
                assert!(queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap());
            }
        }));
    }
    for task in tasks {
        task.await.unwrap();
    }
    let claimed = claimed.lock().await;
    assert_eq!(claimed.len(), 48);
    assert!(claimed.values().all(|&n| n == 1), "{claimed:?}");
    for run_id in submitted.run_ids {
        assert_eq!(status(&queue, run_id).await, RunStatus::Succeeded);
    }
}

#[tokio::test]
async fn identical_runs_are_reused_unless_rerun() {
    let (queue, _dir) = queue().await;
    let yaml = "name: a\nkind: test.sleep\ngrid: { value: [1, 2] }\nseeds: [0, 1]";
    let first = queue.submit(&spec(yaml)).await.unwrap();
    assert_eq!((first.new, first.reused), (4, 0));
    // The same configs spelled differently (defaults written out) are the same runs.
    let second = queue.submit(&spec(&format!("{yaml}\nbase: {{ steps: 1 }}"))).await.unwrap();
    assert_eq!((second.new, second.reused), (0, 4));
    assert_eq!(first.run_ids, second.run_ids);
    let third = queue.submit(&spec(&format!("{yaml}\nrerun: true"))).await.unwrap();
    assert_eq!((third.new, third.reused), (4, 0));
    assert!(third.run_ids.iter().all(|id| !first.run_ids.contains(id)));
}

#[tokio::test]
async fn completion_is_recorded_exactly_once() {
    let (queue, _dir) = queue().await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert!(queue.complete(run_id, &lease.token, &output(1.0)).await.unwrap());
    assert!(!queue.complete(run_id, &lease.token, &output(2.0)).await.unwrap());
    let run = queue.run(run_id).await.unwrap();
    assert_eq!(run.result.unwrap()["metrics"]["value"], 1.0);
    assert_eq!(run.attempts_log.len(), 1);
    // A token that never held the lease is refused.
    let err = queue.complete(run_id, "forged", &output(3.0)).await.unwrap_err();
    assert!(matches!(err, QueueError::StaleLease { .. }), "{err}");
}

/// A run's phase is what its latest heartbeat said; a new lease starts with none, and
/// a succeeded run has none left to be in.
#[tokio::test]
async fn the_phase_is_the_last_heartbeats_until_the_run_ends_or_is_leased_again() {
    let (queue, _dir) = queue().await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    let shown = |run: RunDetail| (run.run.phase, run.run.progress);
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    queue.heartbeat(run_id, &lease.token, Some("train"), 0.25).await.unwrap();
    assert_eq!(shown(queue.run(run_id).await.unwrap()), (Some("train".to_owned()), 0.25));
    queue.heartbeat(run_id, &lease.token, Some("test"), 0.5).await.unwrap();
    assert_eq!(shown(queue.run(run_id).await.unwrap()), (Some("test".to_owned()), 0.5));
    queue.release(run_id, &lease.token).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(shown(queue.run(run_id).await.unwrap()), (None, 0.0), "a new attempt starts from nothing");
    queue.heartbeat(run_id, &lease.token, Some("test"), 0.75).await.unwrap();
    assert!(queue.complete(run_id, &lease.token, &output(1.0)).await.unwrap());
    assert_eq!(shown(queue.run(run_id).await.unwrap()), (None, 1.0));
}

#[tokio::test]
async fn expired_leases_are_requeued_and_stale_tokens_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut settings = support::settings();
    settings.lease = Duration::from_millis(200);
    let queue = support::queue_at(dir.path(), settings).await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    let first = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(queue.reap().await.unwrap(), 0, "a live lease is not reaped");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(queue.reap().await.unwrap(), 1);
    assert_eq!(status(&queue, run_id).await, RunStatus::Queued);
    for err in [
        queue.heartbeat(run_id, &first.token, None, 0.1).await.unwrap_err(),
        queue.report_metrics(run_id, &first.token, &[(0, "loss".into(), 1.0)]).await.unwrap_err(),
        queue.put_artifact(run_id, &first.token, "a.bin", b"x").await.unwrap_err(),
        queue.complete(run_id, &first.token, &output(1.0)).await.unwrap_err(),
    ] {
        assert!(matches!(err, QueueError::StaleLease { .. }), "{err}");
    }
    let second = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(second.attempt, 2);
    assert_ne!(second.token, first.token);
    assert!(queue.complete(run_id, &second.token, &output(1.0)).await.unwrap());
    let outcomes: Vec<String> = queue.run(run_id).await.unwrap().attempts_log.into_iter().map(|a| a.outcome).collect();
    assert_eq!(outcomes, ["lost", "succeeded"]);
}

#[tokio::test]
async fn failures_back_off_exponentially_then_die() {
    let (queue, _dir) = queue().await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep\nmax_attempts: 3")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    let mut delays = Vec::new();
    for attempt in 1..=3u32 {
        let lease = queue
            .claim(&worker_id, &Offer::cpus(2), Duration::from_secs(3))
            .await
            .unwrap()
            .expect("the run comes back");
        assert_eq!(lease.attempt, attempt);
        let failed_at = relnav_server::time::now_ms();
        let outcome = queue.fail(run_id, &lease.token, &retryable("boom")).await.unwrap();
        if attempt < 3 {
            assert_eq!(outcome.status, RunStatus::Queued);
            let not_before: i64 = sqlx::query("SELECT not_before FROM runs WHERE id = ?1")
                .bind(run_id)
                .fetch_one(queue.db().pool())
                .await
                .unwrap()
                .get(0);
            delays.push(not_before - failed_at);
            assert!(
                queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().is_none(),
                "backoff holds the run"
            );
        } else {
            assert_eq!(outcome.status, RunStatus::Dead);
        }
    }
    // Base 50 ms doubling, jitter in [0.5, 1.5).
    assert!((25..=76).contains(&delays[0]), "{delays:?}");
    assert!((50..=151).contains(&delays[1]), "{delays:?}");
    assert_eq!(status(&queue, run_id).await, RunStatus::Dead);
    assert!(queue.claim(&worker_id, &Offer::cpus(2), Duration::from_millis(300)).await.unwrap().is_none());
}

#[tokio::test]
async fn backoff_is_capped() {
    let (queue, _dir) = queue().await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep\nmax_attempts: 10")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    for _ in 1..=6 {
        let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::from_secs(3)).await.unwrap().unwrap();
        let failed_at = relnav_server::time::now_ms();
        queue.fail(run_id, &lease.token, &retryable("boom")).await.unwrap();
        let not_before: i64 = sqlx::query_scalar("SELECT not_before FROM runs WHERE id = ?1")
            .bind(run_id)
            .fetch_one(queue.db().pool())
            .await
            .unwrap();
        // Cap 400 ms times jitter below 1.5.
        assert!(not_before - failed_at <= 601, "{}", not_before - failed_at);
    }
}

#[tokio::test]
async fn errors_that_retrying_cannot_fix_fail_at_once() {
    let (queue, _dir) = queue().await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let worker_id = worker(&queue).await;
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let failure = Failure { error: "bad input".into(), retryable: false, cancelled: false };
    assert_eq!(queue.fail(run_id, &lease.token, &failure).await.unwrap().status, RunStatus::Failed);
    assert_eq!(queue.run(run_id).await.unwrap().run.last_error.as_deref(), Some("bad input"));
}

#[tokio::test]
async fn dependencies_run_first_and_dead_ones_fail_their_dependents() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let first = queue.submit(&spec("name: a\nkind: test.sleep\nbase: { value: 1 }")).await.unwrap();
    let then = queue
        .submit(&spec(&format!(
            "name: b\nkind: test.sleep\nbase: {{ value: 2 }}\npriority: 9\ndepends_on: [{{ sweep: {} }}]",
            first.sweep_id
        )))
        .await
        .unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, first.run_ids[0], "the dependency goes first despite lower priority");
    assert!(queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().is_none(), "the dependent waits");
    queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, then.run_ids[0]);
    queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap();

    let doomed = queue.submit(&spec("name: c\nkind: test.sleep\nbase: { value: 3 }\nmax_attempts: 1")).await.unwrap();
    let orphan = queue
        .submit(&spec(&format!(
            "name: d\nkind: test.sleep\nbase: {{ value: 4 }}\ndepends_on: [{{ run: {} }}]",
            doomed.run_ids[0]
        )))
        .await
        .unwrap();
    let grandchild = queue
        .submit(&spec(&format!(
            "name: e\nkind: test.sleep\nbase: {{ value: 5 }}\ndepends_on: [{{ sweep: {} }}]",
            orphan.sweep_id
        )))
        .await
        .unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, doomed.run_ids[0]);
    assert_eq!(queue.fail(lease.run_id, &lease.token, &retryable("boom")).await.unwrap().status, RunStatus::Dead);
    let orphan_run = queue.run(orphan.run_ids[0]).await.unwrap();
    assert_eq!(orphan_run.run.status, RunStatus::Failed);
    assert_eq!(orphan_run.run.last_error, Some(format!("dependency run {} is dead", doomed.run_ids[0])));
    assert_eq!(status(&queue, grandchild.run_ids[0]).await, RunStatus::Failed, "failure propagates down the chain");
    let unknown = queue.submit(&spec("name: f\nkind: test.sleep\ndepends_on: [{ run: 999 }]")).await.unwrap_err();
    assert!(
        matches!(unknown, QueueError::Invalid(ref err) if err.field.as_deref() == Some("depends_on[0]")),
        "{unknown}"
    );
}

#[tokio::test]
async fn cancel_stops_queued_runs_and_reaches_leased_ones_by_heartbeat() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let submitted = queue.submit(&spec("name: a\nkind: test.sleep\ngrid: { value: [1, 2, 3] }")).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let (cancel, _) = queue.heartbeat(lease.run_id, &lease.token, None, 0.2).await.unwrap();
    assert!(!cancel);
    assert_eq!(queue.cancel_sweep(submitted.sweep_id).await.unwrap(), 3);
    for &run_id in &submitted.run_ids[1..] {
        assert_eq!(status(&queue, run_id).await, RunStatus::Cancelled);
    }
    assert_eq!(status(&queue, lease.run_id).await, RunStatus::Leased);
    let (cancel, _) = queue.heartbeat(lease.run_id, &lease.token, None, 0.3).await.unwrap();
    assert!(cancel, "the heartbeat reply carries the cancel");
    let failure = Failure { error: "cancelled".into(), retryable: false, cancelled: true };
    assert_eq!(queue.fail(lease.run_id, &lease.token, &failure).await.unwrap().status, RunStatus::Cancelled);
    assert!(queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().is_none());
}

/// Cancelled means someone asked: a run completed after its cancel is cancelled (its
/// result not kept), and a worker cannot cancel a run nobody cancelled.
#[tokio::test]
async fn only_a_requested_cancel_makes_a_run_cancelled() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let submitted = queue.submit(&spec("name: a\nkind: test.sleep\ngrid: { value: [1, 2] }")).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    queue.cancel_run(lease.run_id).await.unwrap();
    assert!(queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap());
    let cancelled = queue.run(lease.run_id).await.unwrap();
    assert_eq!(cancelled.run.status, RunStatus::Cancelled);
    assert!(cancelled.result.is_none(), "a cancelled run keeps no result");
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, submitted.run_ids[1]);
    let failure = Failure { error: "cancelled".into(), retryable: false, cancelled: true };
    assert_eq!(queue.fail(lease.run_id, &lease.token, &failure).await.unwrap().status, RunStatus::Failed);
}

/// A sweep with dependencies reuses only finished runs: a queued one, made by another
/// sweep, would not wait for them, so the submission is refused naming depends_on.
#[tokio::test]
async fn depends_on_is_never_dropped_by_reuse() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let first = queue.submit(&spec("name: first\nkind: test.sleep\nbase: { value: 1 }")).await.unwrap();
    let shared = queue.submit(&spec("name: shared\nkind: test.sleep\nbase: { value: 2 }")).await.unwrap();
    let waits =
        format!("name: waits\nkind: test.sleep\nbase: {{ value: 2 }}\ndepends_on: [{{ sweep: {} }}]", first.sweep_id);
    let Err(QueueError::Invalid(err)) = queue.submit(&spec(&waits)).await else { panic!("the dependency was dropped") };
    assert_eq!(err.field.as_deref(), Some("depends_on"), "{err}");
    assert!(err.message.contains(&format!("run {}", shared.run_ids[0])), "{err}");
    // The same sweep submitted twice reuses its own runs, which wait already.
    let again =
        format!("name: again\nkind: test.sleep\nbase: {{ value: 3 }}\ndepends_on: [{{ sweep: {} }}]", first.sweep_id);
    let made = queue.submit(&spec(&again)).await.unwrap();
    let resubmitted = queue.submit(&spec(&again)).await.unwrap();
    assert_eq!((resubmitted.reused, resubmitted.run_ids.clone()), (1, made.run_ids));
    // Once the shared run has succeeded, reusing it loses nothing.
    for _ in 0..3 {
        let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
        queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap();
    }
    let reused = queue.submit(&spec(&waits)).await.unwrap();
    assert_eq!((reused.new, reused.reused), (0, 1));
}

#[tokio::test]
async fn cancelling_a_sweep_spares_runs_another_sweep_shares() {
    let (queue, _dir) = queue().await;
    let first = queue.submit(&spec("name: a\nkind: test.sleep\ngrid: { value: [1, 2] }")).await.unwrap();
    let second = queue.submit(&spec("name: b\nkind: test.sleep\ngrid: { value: [2, 3] }")).await.unwrap();
    assert_eq!(second.reused, 1);
    queue.cancel_sweep(first.sweep_id).await.unwrap();
    assert_eq!(status(&queue, first.run_ids[0]).await, RunStatus::Cancelled);
    assert_eq!(status(&queue, first.run_ids[1]).await, RunStatus::Queued, "shared with sweep b");
}

#[tokio::test]
async fn retry_requeues_ended_runs_only() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep\nmax_attempts: 1")).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    queue.fail(run_id, &lease.token, &retryable("boom")).await.unwrap();
    assert_eq!(status(&queue, run_id).await, RunStatus::Dead);
    queue.retry_run(run_id).await.unwrap();
    let run = queue.run(run_id).await.unwrap().run;
    assert_eq!((run.status, run.attempts), (RunStatus::Queued, 0));
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.attempt, 1);
    assert!(
        matches!(queue.retry_run(run_id).await.unwrap_err(), QueueError::Conflict(_)),
        "leased runs are not retried"
    );
    queue.complete(run_id, &lease.token, &output(1.0)).await.unwrap();
    assert!(matches!(queue.retry_run(run_id).await.unwrap_err(), QueueError::Conflict(_)));
    assert!(matches!(queue.retry_run(12345).await.unwrap_err(), QueueError::NotFound(_)));
}

#[tokio::test]
async fn higher_priority_and_fitting_runs_are_claimed_first() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let low = queue.submit(&spec("name: low\nkind: test.sleep\nbase: { value: 1 }")).await.unwrap();
    let big = queue
        .submit(&spec("name: big\nkind: test.sleep\nbase: { value: 2 }\npriority: 9\nrequires: { cpus: 4 }"))
        .await
        .unwrap();
    let high = queue.submit(&spec("name: high\nkind: test.sleep\nbase: { value: 3 }\npriority: 5")).await.unwrap();
    let order: Vec<i64> = [
        queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap().run_id,
        queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap().run_id,
    ]
    .into();
    assert_eq!(order, [high.run_ids[0], low.run_ids[0]]);
    assert!(queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().is_none(), "4 cpus do not fit 2");
    assert_eq!(queue.claim(&worker_id, &Offer::cpus(4), Duration::ZERO).await.unwrap().unwrap().run_id, big.run_ids[0]);
}

#[tokio::test]
async fn released_leases_do_not_count_as_attempts() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep\nmax_attempts: 1")).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    queue.release(run_id, &lease.token).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.attempt, 1);
    let outcomes: Vec<String> = queue.run(run_id).await.unwrap().attempts_log.into_iter().map(|a| a.outcome).collect();
    assert_eq!(outcomes, ["released", "running"]);
}

#[tokio::test]
async fn metrics_and_artifacts_are_kept_per_run() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let points: Vec<(u64, String, f64)> = (0..1201).map(|step| (step, "loss".to_owned(), step as f64)).collect();
    assert_eq!(queue.report_metrics(run_id, &lease.token, &points).await.unwrap(), 1201);
    queue.report_metrics(run_id, &lease.token, &[(0, "lr".into(), 0.001)]).await.unwrap();
    let sha = queue.put_artifact(run_id, &lease.token, "ckpt.bin", b"weights").await.unwrap();
    assert_eq!(
        queue.get_leased_artifact(run_id, &lease.token, run_id, "ckpt.bin").await.unwrap().unwrap().data,
        b"weights"
    );
    assert!(queue.put_artifact(run_id, &lease.token, "../etc/passwd", b"x").await.is_err());
    queue.complete(run_id, &lease.token, &output(1.0)).await.unwrap();
    let points = |name: Option<&str>| SeriesFilter { after: 0, name: name.map(str::to_owned), limit: 10_000 };
    assert_eq!(queue.metrics(run_id, &points(Some("loss"))).await.unwrap().points.len(), 1201);
    assert_eq!(queue.metrics(run_id, &points(None)).await.unwrap().points.len(), 1202);
    let artifact = queue.artifact(run_id, "ckpt.bin").await.unwrap();
    assert_eq!((artifact.data.as_slice(), artifact.sha256), (&b"weights"[..], sha));
    assert!(matches!(queue.artifact(run_id, "nope").await.unwrap_err(), QueueError::NotFound(_)));
}

#[tokio::test]
async fn configs_read_other_runs_artifacts_by_id_or_alias_and_wait_for_them() {
    let (queue, _dir) = queue().await;
    let kinds = ["test.sleep", "nav.train", "nav.eval", "predict.train", "predict.eval"];
    let worker_id = queue.register_worker(&WorkerInfo::on_host("test", 2, "test", &kinds)).await.unwrap();
    let train_spec = "name: t\nkind: nav.train\nbase: { policy: compact, train: { total_env_steps: 32 } }";
    let train = queue.submit(&spec(train_spec)).await.unwrap().run_ids[0];
    // Reading a run still queued is accepted: the reader waits for it.
    let eval_spec = format!(
        "name: e\nkind: nav.eval\nbase: {{ policy: rl, checkpoint: {{ run: {train}, artifact: policy.final.bpk }} }}"
    );
    let eval = queue.submit(&spec(&eval_spec)).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, train, "the reader is not claimable before its input succeeded");
    queue.put_artifact(train, &lease.token, "policy.final.bpk", b"policy").await.unwrap();
    queue.complete(train, &lease.token, &output(1.0)).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, eval);
    let input = queue.get_leased_artifact(eval, &lease.token, train, "policy.final.bpk").await.unwrap();
    assert_eq!(input.unwrap().data, b"policy");
    let stranger = queue.submit(&spec("name: s\nkind: test.sleep")).await.unwrap().run_ids[0];
    let refused = queue.get_leased_artifact(eval, &lease.token, stranger, "x").await.unwrap_err();
    assert!(matches!(refused, QueueError::Forbidden(_)), "{refused}");

    // Bad references are refused naming the field, and store nothing.
    let sweeps_before = queue.sweeps().await.unwrap().len();
    let bad =
        |checkpoint: String| format!("name: bad\nkind: nav.eval\nbase: {{ policy: rl, checkpoint: {checkpoint} }}");
    for (checkpoint, needle) in [
        ("{ run: 999, artifact: policy.final.bpk }".to_owned(), "run 999 not found"),
        (format!("{{ run: {stranger}, artifact: policy.final.bpk }}"), "is a test.sleep run"),
        (format!("{{ run: {train}, artifact: nothing.bpk }}"), "has no artifact"),
        ("{ alias: nobody, artifact: policy.final.bpk }".to_owned(), "alias `nobody` not found"),
        // A worker opens what a file reference names on its own host.
        ("/dev/zero".to_owned(), "must be relative to the worker's data directory"),
        ("../../etc/passwd".to_owned(), "without `..`"),
        ("policies/../../../x.bpk".to_owned(), "without `..`"),
    ] {
        let Err(QueueError::Invalid(err)) = queue.submit(&spec(&bad(checkpoint.clone()))).await else {
            panic!("{checkpoint} accepted")
        };
        assert_eq!(err.field.as_deref(), Some("base.checkpoint"), "{checkpoint}: {err}");
        assert!(err.message.contains(needle), "{checkpoint}: {err}");
    }
    // A synthetic dataset's folder is read in place on the worker's host: confined alike.
    for split in ["/etc", "../../home", "crowds/../../.."] {
        let sweep =
            format!("name: bad\nkind: predict.train\nbase: {{ dataset: {{ name: synthetic, split: \"{split}\" }} }}");
        let Err(QueueError::Invalid(err)) = queue.submit(&spec(&sweep)).await else { panic!("{split} accepted") };
        assert_eq!(err.field.as_deref(), Some("base.dataset.split"), "{split}: {err}");
    }
    assert_eq!(queue.sweeps().await.unwrap().len(), sweeps_before);

    // An alias is resolved at submission: the stored config names its run.
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, stranger);
    queue.complete(stranger, &lease.token, &output(1.0)).await.unwrap();
    let predictor = queue.submit(&spec("name: p\nkind: predict.train")).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    assert_eq!(lease.run_id, predictor);
    queue.put_artifact(predictor, &lease.token, "checkpoint.best.bpk", b"model").await.unwrap();
    queue.complete(predictor, &lease.token, &output(1.0)).await.unwrap();
    queue.set_alias("best", predictor).await.unwrap();
    let scored = "name: pe\nkind: predict.eval\nbase: { checkpoint: { alias: best, artifact: checkpoint.best.bpk } }";
    let scored = queue.submit(&spec(scored)).await.unwrap().run_ids[0];
    let stored = queue.run(scored).await.unwrap();
    assert_eq!(stored.config["checkpoint"], serde_json::json!({ "run": predictor, "artifact": "checkpoint.best.bpk" }));
    assert_eq!(stored.depends_on, vec![predictor]);
}

#[tokio::test]
async fn a_worker_draining_a_sweep_takes_its_runs_and_their_dependencies_only() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let needed = queue.submit(&spec("name: needed\nkind: test.sleep\nbase: { value: 1 }")).await.unwrap();
    let other = queue.submit(&spec("name: other\nkind: test.sleep\nbase: { value: 2 }\npriority: 9")).await.unwrap();
    let drained = queue
        .submit(&spec(&format!(
            "name: drained\nkind: test.sleep\nbase: {{ value: 3 }}\ndepends_on: [{{ sweep: {} }}]",
            needed.sweep_id
        )))
        .await
        .unwrap();
    let offer = Offer { cpus: 2, sweeps: vec![drained.sweep_id] };
    let mut taken = Vec::new();
    while let Some(lease) = queue.claim(&worker_id, &offer, Duration::ZERO).await.unwrap() {
        taken.push(lease.run_id);
        queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap();
    }
    assert_eq!(taken, [needed.run_ids[0], drained.run_ids[0]], "the dependency, then the sweep's run; never the other");
    assert_eq!(status(&queue, other.run_ids[0]).await, RunStatus::Queued);
    let unknown = Offer { cpus: 2, sweeps: vec![drained.sweep_id + 100] };
    let err = queue.claim(&worker_id, &unknown, Duration::ZERO).await.unwrap_err();
    assert!(matches!(&err, QueueError::Invalid(spec) if spec.field.as_deref() == Some("sweep_ids")), "{err}");
}

#[tokio::test]
async fn workers_are_listed_with_where_they_run_and_what_they_hold() {
    let (queue, _dir) = queue().await;
    let mut task = WorkerInfo::on_host("node3", 8, "test", &["test.sleep"]);
    task.name = "slurm-41_1@node3".into();
    task.slurm_job = Some("41".into());
    let in_job = queue.register_worker(&task).await.unwrap();
    let outside = worker(&queue).await;
    let run = queue.submit(&spec("name: one\nkind: test.sleep")).await.unwrap().run_ids[0];
    let lease = queue.claim(&in_job, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a run");
    assert_eq!(lease.run_id, run);

    let job = queue.workers(Some("41")).await.unwrap();
    assert_eq!(job.len(), 1);
    assert_eq!(
        (job[0].id.as_str(), job[0].name.as_str(), job[0].host.as_str()),
        (in_job.as_str(), "slurm-41_1@node3", "node3")
    );
    assert_eq!(job[0].leased_runs, [run]);
    let all = queue.workers(None).await.unwrap();
    let bare = all.iter().find(|w| w.id == outside).expect("the other worker");
    assert_eq!((bare.name.as_str(), bare.slurm_job.as_deref(), bare.leased_runs.len()), ("test", None, 0));
    assert!(queue.workers(Some("42")).await.unwrap().is_empty());
    let attempt = &queue.run(run).await.unwrap().attempts_log[0];
    assert_eq!(attempt.worker_name.as_deref(), Some("slurm-41_1@node3"), "an attempt says where it ran");
}

/// Registrations do not pile up: a worker unseen for a day that holds no lease is
/// forgotten at the next registration, its attempts keeping its name; one holding a lease
/// stays whatever its age.
#[tokio::test]
async fn workers_long_gone_are_forgotten_and_their_attempts_keep_their_names() {
    let (queue, _dir) = queue().await;
    let mut gone = WorkerInfo::on_host("old-host", 2, "test", &["test.sleep"]);
    gone.name = "old".into();
    let gone = queue.register_worker(&gone).await.unwrap();
    let holding = worker(&queue).await;
    let runs = queue.submit(&spec("name: a\nkind: test.sleep\ngrid: { value: [1, 2] }")).await.unwrap().run_ids;
    let lease = queue.claim(&gone, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    queue.complete(lease.run_id, &lease.token, &output(1.0)).await.unwrap();
    queue.claim(&holding, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let two_days_ago = relnav_server::time::now_ms() - 2 * 24 * 3600 * 1000;
    sqlx::query("UPDATE workers SET last_seen_at = ?1").bind(two_days_ago).execute(queue.db().pool()).await.unwrap();
    worker(&queue).await;
    let ids: Vec<String> = queue.workers(None).await.unwrap().into_iter().map(|w| w.id).collect();
    assert!(!ids.contains(&gone), "{ids:?}");
    assert!(ids.contains(&holding), "a worker holding a lease is kept: {ids:?}");
    let attempt = &queue.run(runs[0]).await.unwrap().attempts_log[0];
    assert_eq!(attempt.worker_name.as_deref(), Some("old"), "the attempt still says where it ran");
}

/// Registrations are bounded: past `max_workers` an idle worker unseen for a lease period
/// is forgotten to make room, and when every registered worker was seen within one the
/// registration is refused, storing nothing.
#[tokio::test]
async fn registrations_past_max_workers_forget_idle_workers_or_are_refused() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut settings = support::settings();
    settings.max_workers = 3;
    let queue = support::queue_at(dir.path(), settings).await;
    let first = worker(&queue).await;
    let holding = worker(&queue).await;
    worker(&queue).await;
    queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap();
    queue.claim(&holding, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let refused = queue.register_worker(&WorkerInfo::on_host("h", 2, "test", &["test.sleep"])).await;
    assert!(matches!(&refused, Err(QueueError::Exhausted(message)) if message.contains("max_workers")), "{refused:?}");
    assert_eq!(queue.workers(None).await.unwrap().len(), 3, "a refused registration stores nothing");
    // Two of them idle and unseen for longer than a lease, one holding a lease: the idle
    // ones make room, the one holding a lease stays.
    let lease_ago = relnav_server::time::now_ms() - 10_000;
    sqlx::query("UPDATE workers SET last_seen_at = ?1").bind(lease_ago).execute(queue.db().pool()).await.unwrap();
    let newest = worker(&queue).await;
    let ids: Vec<String> = queue.workers(None).await.unwrap().into_iter().map(|w| w.id).collect();
    assert_eq!(ids.len(), 2, "{ids:?}");
    assert!(ids.contains(&holding) && ids.contains(&newest) && !ids.contains(&first), "{ids:?}");
}

#[tokio::test]
async fn a_replaced_artifact_keeps_one_blob_and_shared_blobs_stay_while_referenced() {
    let (queue, _dir) = queue().await;
    let worker_id = worker(&queue).await;
    let run_id = queue.submit(&spec("name: a\nkind: test.sleep")).await.unwrap().run_ids[0];
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().unwrap();
    let blobs = || async {
        let pool = queue.db().pool();
        sqlx::query_scalar::<_, i64>("SELECT COUNT(*) FROM blobs").fetch_one(pool).await.unwrap()
    };
    for update in 0..5u8 {
        queue.put_artifact(run_id, &lease.token, "checkpoint.last.bpk", &[update; 64]).await.unwrap();
    }
    assert_eq!(blobs().await, 1, "each checkpoint replaced the one before it");
    // The same bytes under a second name share the blob; replacing one keeps it for the other.
    queue.put_artifact(run_id, &lease.token, "policy.final.bpk", &[4u8; 64]).await.unwrap();
    queue.put_artifact(run_id, &lease.token, "checkpoint.last.bpk", b"newer").await.unwrap();
    assert_eq!(blobs().await, 2);
    let kept = queue.artifact(run_id, "policy.final.bpk").await.unwrap();
    assert_eq!(kept.data, [4u8; 64]);
    // Storing the same bytes again under the same name deletes nothing.
    queue.put_artifact(run_id, &lease.token, "checkpoint.last.bpk", b"newer").await.unwrap();
    assert_eq!(queue.artifact(run_id, "checkpoint.last.bpk").await.unwrap().data, b"newer");
}

/// A `nav.eval` sweep of `n_horizons` x `n_radii` runs (intrusion horizons 1.. by radii
/// 0.01..), told apart from other documents by its `episodes`.
fn eval_grid(episodes: u32, n_horizons: usize, n_radii: usize) -> SweepSpec {
    let horizons: Vec<String> = (1..=n_horizons).map(|h| h.to_string()).collect();
    let radii: Vec<String> = (1..=n_radii).map(|r| format!("{:.2}", r as f64 / 100.0)).collect();
    spec(&format!(
        "name: probe-{episodes}\nkind: nav.eval\nbase: {{ episodes: {episodes} }}\n\
         grid: {{ intrusion_horizon: [{}], intrusion_radius: [{}] }}",
        horizons.join(", "),
        radii.join(", ")
    ))
}

/// What a run's heartbeats met while something else used the queue.
#[derive(Debug)]
struct Heartbeats {
    /// Heartbeats sent.
    sent: u32,
    /// The longest one took.
    longest: Duration,
    /// The errors of those that failed.
    failures: Vec<String>,
}

/// Runs `work` while a leased run heartbeats in a loop, every 20 ms from before `work`
/// starts until it ends.
async fn while_heartbeating<T>(queue: &Queue, work: impl Future<Output = T>) -> (T, Heartbeats) {
    let worker_id = worker(queue).await;
    queue.submit(&spec("name: leased\nkind: test.sleep\nbase: { value: 7 }")).await.unwrap();
    let lease = queue.claim(&worker_id, &Offer::cpus(2), Duration::ZERO).await.unwrap().expect("a run to lease");
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (started_tx, started_rx) = tokio::sync::oneshot::channel();
    let heartbeats = tokio::spawn({
        let (queue, stop) = (queue.clone(), stop.clone());
        async move {
            let mut heartbeats = Heartbeats { sent: 0, longest: Duration::ZERO, failures: Vec::new() };
            let mut first = Some(started_tx);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let started = std::time::Instant::now();
                let reply = queue.heartbeat(lease.run_id, &lease.token, None, 0.5).await;
                heartbeats.longest = heartbeats.longest.max(started.elapsed());
                heartbeats.sent += 1;
                if let Err(err) = reply {
                    heartbeats.failures.push(err.to_string());
                }
                if let Some(first) = first.take() {
                    let _ = first.send(());
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            heartbeats
        }
    });
    started_rx.await.expect("the first heartbeat is sent");
    let out = work.await;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    (out, heartbeats.await.unwrap())
}

/// A queue with the coordinator's default bounds on sweeps and requests (and tests'
/// quick leases).
async fn queue_with_standard_bounds() -> (Queue, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let standard = QueueSettings::standard("test");
    let mut settings = support::settings();
    settings.max_runs_per_sweep = standard.max_runs_per_sweep;
    settings.max_runs_per_request = standard.max_runs_per_request;
    (support::queue_at(dir.path(), settings).await, dir)
}

/// Asserts that every heartbeat succeeded and none waited a second.
fn assert_heartbeats_kept_up(heartbeats: &Heartbeats) {
    assert!(heartbeats.failures.is_empty(), "{heartbeats:?}");
    assert!(0 < heartbeats.sent && heartbeats.longest < Duration::from_secs(1), "{heartbeats:?}");
}

/// Asserts that only the heartbeating run's sweep and run are stored.
async fn assert_only_the_leased_run_is_stored(queue: &Queue) {
    let sweeps: Vec<String> = queue.sweeps().await.unwrap().into_iter().map(|sweep| sweep.name).collect();
    assert_eq!(sweeps, ["leased"]);
    let runs = queue.runs(&RunFilter { limit: 10, ..RunFilter::default() }).await.unwrap().runs;
    assert_eq!(runs.len(), 1, "{runs:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_of_250000_runs_is_refused_whole_while_heartbeats_go_on() {
    let (queue, _dir) = queue_with_standard_bounds().await;
    // 25 documents within the per-sweep bound, 10,000 runs each.
    let specs: Vec<SweepSpec> = (0..25).map(|doc| eval_grid(100 + doc, 100, 100)).collect();
    let (submitted, heartbeats) = while_heartbeating(&queue, queue.submit_all(&specs)).await;
    match submitted {
        Err(QueueError::Invalid(err)) => {
            assert_eq!(err.field.as_deref(), Some("grid"), "{err}");
            assert!(err.message.contains("250000 runs") && err.message.contains("max_runs_per_request"), "{err}");
        }
        other => panic!(
            "a 250,000-run request was not refused ({:?} sweeps stored); heartbeats: {heartbeats:?}",
            other.map(|submitted| submitted.len())
        ),
    }
    assert_heartbeats_kept_up(&heartbeats);
    assert_only_the_leased_run_is_stored(&queue).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_largest_request_allowed_is_stored_while_heartbeats_wait_under_a_second() {
    let (queue, _dir) = queue_with_standard_bounds().await;
    let cap = queue.settings().max_runs_per_request;
    assert_eq!(cap % 100, 0, "documents of 100 runs fill the request");
    // One run more than the cap is refused whole, before anything is stored.
    let mut specs: Vec<SweepSpec> = (0..cap / 100).map(|doc| eval_grid(100 + doc as u32, 100, 1)).collect();
    specs.push(eval_grid(99, 1, 1));
    let over = queue.submit_all(&specs).await.expect_err("a request over the cap is refused");
    assert!(matches!(&over, QueueError::Invalid(err) if err.field.as_deref() == Some("grid")), "{over}");
    assert!(over.to_string().contains(&format!("{} runs", cap + 1)), "{over}");
    assert_eq!(queue.sweeps().await.unwrap().len(), 0);

    specs.pop();
    let (submitted, heartbeats) = while_heartbeating(&queue, queue.submit_all(&specs)).await;
    let stored: usize = submitted.expect("the largest request allowed is stored").iter().map(|s| s.new).sum();
    assert_eq!(stored, cap);
    eprintln!("{cap} runs stored; heartbeats: {heartbeats:?}");
    assert_heartbeats_kept_up(&heartbeats);
}
