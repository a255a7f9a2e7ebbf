//! Which stage the generator is in, on stderr, once generation has taken more
//! than a second (for `vs inspect` and `vs gen`); nothing for a fast run.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Shows progress while alive (set as `vs_derive::progress`'s hook).
pub struct Progress {
    done: Arc<AtomicBool>,
    ticker: Option<JoinHandle<()>>,
}

/// After this long without finishing, the current stage is shown.
const AFTER: Duration = Duration::from_secs(1);

impl Progress {
    /// Start showing the generator's stages for `what` (a feature name or file).
    pub fn start(what: &str) -> Progress {
        let stage: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
        let hook_stage = Arc::clone(&stage);
        vs_derive::progress::set_hook(Some(Box::new(move |s| {
            if let Ok(mut g) = hook_stage.lock() {
                *g = Some(s.to_string());
            }
        })));
        let done = Arc::new(AtomicBool::new(false));
        let stop = Arc::clone(&done);
        let what = what.to_string();
        let ticker = std::thread::spawn(move || {
            let t0 = Instant::now();
            let mut shown: Option<String> = None;
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                if t0.elapsed() < AFTER {
                    continue;
                }
                let now = stage.lock().ok().and_then(|g| g.clone());
                if now.is_some() && now != shown {
                    eprintln!(
                        "vs: {what}: {} ({:.1} s)",
                        now.as_deref().unwrap_or(""),
                        t0.elapsed().as_secs_f64()
                    );
                    shown = now;
                }
            }
        });
        Progress {
            done,
            ticker: Some(ticker),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.ticker.take() {
            let _ = t.join();
        }
        vs_derive::progress::set_hook(None);
    }
}
