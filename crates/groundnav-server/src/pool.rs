//! The bounded pool for CPU work.
//!
//! Handlers never run image or planning work on the async runtime. Each job first takes an
//! admission slot (`workers + queue` of them): when none is free the request is refused at once
//! with 503 and `Retry-After`, so a burst is shed instead of queued without bound and the latency
//! of admitted requests stays bounded. An admitted job then waits for one of `workers` execution
//! slots and runs on one of tokio's blocking threads. Both slots stay taken until the job has
//! finished, even when the request that asked for it timed out or went away, so no more than
//! `workers` jobs ever run.
//!
//! By default ([`LoneJobs::OneCore`]) every job keeps its parallel stages on one thread of its
//! own (a one-thread rayon pool per blocking thread), alone or not: a job takes about as long
//! alone as beside others, and the throughput grows with the jobs in flight up to `workers`. With
//! [`LoneJobs::Spread`] a job that starts while no other runs is moved onto rayon's global pool,
//! and the pipeline's parallel stages spread over every core: a lone car's frames are answered
//! sooner, but a second car's jobs then find the cores taken, so the throughput at concurrency 2
//! is only 1.1-1.6x that of one (against 1.6-2.2x). A job that starts while others run keeps to
//! its own thread in either mode: the cores are already busy, and splitting would only add
//! overhead and make the jobs wait on each other's pieces (docs/benchmarks.md has both, measured).

use crate::error::ApiError;
use crate::metrics::Metrics;
use std::sync::Arc;
use tokio::sync::Semaphore;

/// Where a job that starts while no other runs does its parallel stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoneJobs {
    /// On one thread of its own, as when others run (the default: about as long alone as
    /// beside others, and the throughput grows with the jobs in flight).
    #[default]
    OneCore,
    /// On rayon's global pool, over every core (the lowest latency for a job alone).
    Spread,
}

/// Execution and admission slots.
#[derive(Debug, Clone)]
pub struct CpuPool {
    execute: Arc<Semaphore>,
    admit: Arc<Semaphore>,
    workers: usize,
    queue: usize,
    lone_jobs: LoneJobs,
}

thread_local! {
    /// The one-thread pool that runs this blocking thread's jobs when others run beside them
    /// (`None` if the thread could not be started: the job then runs on the global pool).
    static LANE: Option<rayon::ThreadPool> = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|_| "groundnav-lane".into())
        .build()
        .ok();
}

impl CpuPool {
    /// A pool running `workers` jobs at once with up to `queue` more waiting, every job on one
    /// core.
    pub fn new(workers: usize, queue: usize) -> Self {
        Self::with_lone_jobs(workers, queue, LoneJobs::default())
    }

    /// A pool running `workers` jobs at once with up to `queue` more waiting, lone jobs placed
    /// as `lone_jobs` says.
    pub fn with_lone_jobs(workers: usize, queue: usize, lone_jobs: LoneJobs) -> Self {
        let workers = workers.max(1);
        Self {
            execute: Arc::new(Semaphore::new(workers)),
            admit: Arc::new(Semaphore::new(workers + queue)),
            workers,
            queue,
            lone_jobs,
        }
    }

    /// Where lone jobs run.
    pub fn lone_jobs(&self) -> LoneJobs {
        self.lone_jobs
    }

    /// Jobs that may run at once.
    pub fn workers(&self) -> usize {
        self.workers
    }

    /// Jobs that may wait.
    pub fn queue(&self) -> usize {
        self.queue
    }

    /// Jobs running on a worker now (at most [`workers`](Self::workers)).
    pub fn running(&self) -> usize {
        self.workers
            .saturating_sub(self.execute.available_permits())
    }

    /// Jobs admitted and waiting for a worker now (the queue depth, at most
    /// [`queue`](Self::queue)).
    pub fn waiting(&self) -> usize {
        (self.workers + self.queue)
            .saturating_sub(self.admit.available_permits())
            .saturating_sub(self.running())
    }

    /// Runs `job` on a blocking thread, or refuses with 503 when the pool and its queue are full.
    ///
    /// A job that panics is answered with a 500 (`internal`); the pool goes on.
    pub async fn run<T, F>(&self, metrics: &Metrics, job: F) -> Result<T, ApiError>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        let Ok(admitted) = self.admit.clone().try_acquire_owned() else {
            metrics.count_shed();
            return Err(ApiError::overloaded());
        };
        let slot = self
            .execute
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| ApiError::internal("the worker pool is closed"))?;
        let (execute, workers) = (self.execute.clone(), self.workers);
        let spread = self.lone_jobs == LoneJobs::Spread;
        tokio::task::spawn_blocking(move || {
            // Held until the job ends or unwinds.
            let _slots = (slot, admitted);
            // Only this job holds an execution slot: it runs alone.
            if spread && execute.available_permits() + 1 >= workers {
                // On one of the global pool's own threads, so that the stages' parallel pieces
                // are shared out by work stealing rather than injected from outside one by one.
                rayon::scope(|_| job())
            } else {
                LANE.with(|lane| match lane {
                    Some(lane) => lane.install(job),
                    None => job(),
                })
            }
        })
        .await
        .map_err(|e| {
            let why = if e.is_panic() {
                panic_message(e.into_panic().as_ref()).to_string()
            } else {
                "cancelled".to_string()
            };
            ApiError::internal(format!("a worker failed: {why}"))
        })
    }
}

impl CpuPool {
    /// Runs `job` on a blocking thread only if an execution slot is free at this moment;
    /// `None` (nothing run) when every worker is busy, or when the job panicked.
    ///
    /// For work nobody waits on, such as encoding an observer's update: it takes no admission
    /// slot, so it never makes a request or a car's frame be shed; a job admitted while it
    /// runs waits for it at most once (the job's own duration). Not counted as shed when
    /// refused.
    pub async fn run_if_idle<T, F>(&self, job: F) -> Option<T>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        let slot = self.execute.clone().try_acquire_owned().ok()?;
        tokio::task::spawn_blocking(move || {
            let _slot = slot;
            LANE.with(|lane| match lane {
                Some(lane) => lane.install(job),
                None => job(),
            })
        })
        .await
        .ok()
    }
}

/// The text of a panic's payload, when it has one.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("panicked")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    /// Starts an ordinary job that holds a worker until the returned sender sends; returns once
    /// the job runs.
    async fn occupy(
        pool: &CpuPool,
        metrics: &Arc<Metrics>,
    ) -> (
        tokio::task::JoinHandle<Result<(), ApiError>>,
        std::sync::mpsc::Sender<()>,
    ) {
        let (started_tx, started_rx) = std::sync::mpsc::channel();
        let (release_tx, release_rx) = std::sync::mpsc::channel::<()>();
        let job = {
            let (pool, metrics) = (pool.clone(), metrics.clone());
            tokio::spawn(async move {
                pool.run(&metrics, move || {
                    started_tx.send(()).unwrap();
                    release_rx.recv().unwrap();
                })
                .await
            })
        };
        tokio::task::spawn_blocking(move || started_rx.recv().unwrap())
            .await
            .unwrap();
        (job, release_tx)
    }

    /// A burst of 10 jobs on 2 workers with a queue of 1: exactly 3 run, 7 are shed at once.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_burst_beyond_workers_and_queue_is_shed() {
        let pool = CpuPool::new(2, 1);
        let metrics = Arc::new(Metrics::default());
        let mut handles = Vec::new();
        for _ in 0..10 {
            let (pool, metrics) = (pool.clone(), metrics.clone());
            handles.push(tokio::spawn(async move {
                pool.run(&metrics, || std::thread::sleep(Duration::from_millis(200)))
                    .await
            }));
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // 50 ms into 200 ms jobs: two run, one waits for a worker.
        assert_eq!((pool.running(), pool.waiting()), (2, 1));
        let mut ok = 0;
        let mut shed = 0;
        for h in handles {
            match h.await.unwrap() {
                Ok(()) => ok += 1,
                Err(e) => {
                    assert_eq!(e.status, axum::http::StatusCode::SERVICE_UNAVAILABLE);
                    assert_eq!(e.retry_after_s, Some(1));
                    shed += 1;
                }
            }
        }
        assert_eq!((ok, shed), (3, 7));
        assert!(metrics.render().contains("groundnav_requests_shed_total 7"));
        assert_eq!((pool.running(), pool.waiting()), (0, 0));
        // Once the burst is over, the pool admits again.
        assert!(pool.run(&metrics, || 1).await.is_ok());
    }

    /// A job that panics is a 500 naming the panic, and its slots are given back.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panicking_job_is_an_internal_error_and_frees_its_slot() {
        let pool = CpuPool::new(1, 0);
        let metrics = Metrics::default();
        let err = pool
            .run(&metrics, || -> u32 { panic!("bad frame") })
            .await
            .unwrap_err();
        assert_eq!(err.status, axum::http::StatusCode::INTERNAL_SERVER_ERROR);
        assert!(err.message.contains("bad frame"), "{}", err.message);
        assert_eq!(pool.run(&metrics, || 7).await.unwrap(), 7);
    }

    /// A request that goes away does not free its slots before its job ends: with one worker
    /// and no queue, a second job is shed while the abandoned one still runs.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn an_abandoned_job_keeps_its_slot_until_it_ends() {
        let pool = CpuPool::new(1, 0);
        let metrics = Arc::new(Metrics::default());
        let (abandoned, release_tx) = occupy(&pool, &metrics).await;
        abandoned.abort();
        let _ = abandoned.await;
        let shed = pool.run(&metrics, || ()).await.unwrap_err();
        assert_eq!(shed.status, axum::http::StatusCode::SERVICE_UNAVAILABLE);
        release_tx.send(()).unwrap();
        // The job ends, its slots come back, and the pool admits again.
        let mut admitted = false;
        for _ in 0..200 {
            if pool.run(&metrics, || ()).await.is_ok() {
                admitted = true;
                break;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        assert!(admitted);
    }

    /// With `Spread` a lone job runs on the global pool's threads; a job that starts while
    /// another runs gets a pool of one thread to itself.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_lone_job_spreads_and_a_job_with_company_keeps_to_one_thread() {
        let pool = CpuPool::with_lone_jobs(2, 0, LoneJobs::Spread);
        let metrics = Arc::new(Metrics::default());
        let threads = || {
            (
                rayon::current_num_threads(),
                rayon::current_thread_index().is_some(),
            )
        };
        let global = rayon::current_num_threads();
        assert_eq!(pool.run(&metrics, threads).await.unwrap(), (global, true));

        let (started_tx, started_rx) = std::sync::mpsc::channel();
        let (release_tx, release_rx) = std::sync::mpsc::channel::<()>();
        let first = {
            let (pool, metrics) = (pool.clone(), metrics.clone());
            tokio::spawn(async move {
                pool.run(&metrics, move || {
                    started_tx.send(()).unwrap();
                    release_rx.recv().unwrap();
                    threads()
                })
                .await
            })
        };
        tokio::task::spawn_blocking(move || started_rx.recv().unwrap())
            .await
            .unwrap();
        assert_eq!(pool.run(&metrics, threads).await.unwrap(), (1, true));
        release_tx.send(()).unwrap();
        assert_eq!(first.await.unwrap().unwrap(), (global, true));
    }

    /// By default (`OneCore`) a lone job gets a pool of one thread too (on a machine with more
    /// than one core the global pool has more, so the test tells the two apart there).
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn by_default_a_lone_job_keeps_to_one_thread() {
        let pool = CpuPool::new(2, 0);
        assert_eq!(pool.lone_jobs(), LoneJobs::OneCore);
        let metrics = Metrics::default();
        let threads = || {
            (
                rayon::current_num_threads(),
                rayon::current_thread_index().is_some(),
            )
        };
        assert_eq!(pool.run(&metrics, threads).await.unwrap(), (1, true));
        let spread = CpuPool::with_lone_jobs(2, 0, LoneJobs::Spread);
        assert_eq!(spread.lone_jobs(), LoneJobs::Spread);
    }

    /// An idle-only job runs when a worker is free, is refused (and not counted as shed) when
    /// every worker is busy, and takes no admission slot: an ordinary job beside it is admitted.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn an_idle_only_job_runs_on_a_free_worker_and_never_sheds_others() {
        let pool = CpuPool::new(1, 0);
        let metrics = Arc::new(Metrics::default());
        assert_eq!(pool.run_if_idle(|| 5).await, Some(5));
        let (busy, release_tx) = occupy(&pool, &metrics).await;
        assert_eq!(pool.run_if_idle(|| 6).await, None);
        release_tx.send(()).unwrap();
        busy.await.unwrap().unwrap();
        assert!(metrics.render().contains("groundnav_requests_shed_total 0"));

        // While an idle-only job holds the one worker, an ordinary job is admitted (it waits
        // for the worker instead of being shed).
        let (held_tx, held_rx) = std::sync::mpsc::channel();
        let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
        let idle = {
            let pool = pool.clone();
            tokio::spawn(async move {
                pool.run_if_idle(move || {
                    held_tx.send(()).unwrap();
                    go_rx.recv().unwrap();
                    1
                })
                .await
            })
        };
        tokio::task::spawn_blocking(move || held_rx.recv().unwrap())
            .await
            .unwrap();
        let ordinary = {
            let (pool, metrics) = (pool.clone(), metrics.clone());
            tokio::spawn(async move { pool.run(&metrics, || 2).await })
        };
        tokio::time::sleep(Duration::from_millis(50)).await;
        go_tx.send(()).unwrap();
        assert_eq!(idle.await.unwrap(), Some(1));
        assert_eq!(ordinary.await.unwrap().unwrap(), 2);
        assert!(metrics.render().contains("groundnav_requests_shed_total 0"));
    }
}
