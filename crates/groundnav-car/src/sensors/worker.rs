//! A sensor's reading thread: runs until asked to stop (its loop watches the flag) or until it
//! fails; stopped and joined when dropped.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A named thread whose body gets a stop flag and returns the error it ended on, if any.
pub struct Worker {
    name: &'static str,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Option<std::io::Error>>>,
}

impl Worker {
    /// Starts `body` on a thread called `name`; `body` should return soon after the flag it
    /// is given turns true.
    pub fn spawn<F>(name: &'static str, body: F) -> std::io::Result<Self>
    where
        F: FnOnce(&AtomicBool) -> Option<std::io::Error> + Send + 'static,
    {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || body(&flag))?;
        Ok(Worker {
            name,
            stop,
            handle: Some(handle),
        })
    }

    /// Stops the thread and returns the error it ended on, if any (once; later calls `None`).
    pub fn stop(&mut self) -> Option<std::io::Error> {
        self.stop.store(true, Ordering::Relaxed);
        let h = self.handle.take()?;
        h.join().unwrap_or_else(|_| {
            Some(std::io::Error::other(format!(
                "{} thread panicked",
                self.name
            )))
        })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}
