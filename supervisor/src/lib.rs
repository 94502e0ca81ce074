//! The child processes of `kohonav launch`, the system tests and the bench, supervised one way:
//! spawn a named child (its stdout and stderr to log files if asked), signal it, stop it
//! (SIGINT, after a grace period SIGTERM, after another SIGKILL: what ROS launch does), stop a
//! set of children one after another in a given order, reap each, and report how each ended
//! (exit status or signal, and what was sent to stop it).
//!
//! A [`Child`] still running when dropped is killed and reaped, so a test that panics, or a
//! caller that returns early with an error, leaves no orphan behind. DDS-free: the only
//! dependencies are libc (kill(2), signal(2)) and thiserror.

use std::fmt;
use std::fs::File;
use std::io;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("creating {}: {source}", path.display())]
    Create { path: PathBuf, source: io::Error },
    #[error("starting {}: {source}", program.display())]
    Start { program: PathBuf, source: io::Error },
}

pub type Result<T> = std::result::Result<T, Error>;

/// How often a waiting child is looked at (a `waitpid(WNOHANG)`: cheap).
const POLL: Duration = Duration::from_millis(10);

/// The signals a supervisor sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    Int,
    Term,
    Kill,
}

impl Signal {
    pub fn raw(self) -> libc::c_int {
        match self {
            Signal::Int => libc::SIGINT,
            Signal::Term => libc::SIGTERM,
            Signal::Kill => libc::SIGKILL,
        }
    }

    pub fn name(self) -> &'static str {
        signal_name(self.raw())
    }
}

/// `SIGINT`, `SIGTERM`, ... for the signals a node is stopped or dies by; `signal` otherwise.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGHUP => "SIGHUP",
        _ => "signal",
    }
}

/// How long [`Child::stop`] waits after SIGINT before SIGTERM, and after SIGTERM before SIGKILL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grace {
    pub sigterm_after: Duration,
    pub sigkill_after: Duration,
}

impl Default for Grace {
    /// ROS launch's defaults: 5 s from SIGINT to SIGTERM, 5 s more to SIGKILL.
    fn default() -> Grace {
        Grace {
            sigterm_after: Duration::from_secs(5),
            sigkill_after: Duration::from_secs(5),
        }
    }
}

/// Sends `cmd`'s stderr to the file `stderr` and its stdout to `stdout` (each created or
/// truncated); `None` leaves that stream as `cmd` has it.
pub fn log_to(cmd: &mut Command, stderr: Option<&Path>, stdout: Option<&Path>) -> Result<()> {
    let create = |path: &Path| {
        File::create(path).map_err(|source| Error::Create {
            path: path.to_path_buf(),
            source,
        })
    };
    if let Some(p) = stderr {
        cmd.stderr(create(p)?);
    }
    if let Some(p) = stdout {
        cmd.stdout(create(p)?);
    }
    Ok(())
}

/// A named child process. Killed (SIGKILL) and reaped when dropped if it still runs.
#[derive(Debug)]
pub struct Child {
    pub name: String,
    /// The process itself, for its pid and pipes. Its exit status once reaped is kept by std,
    /// so a `try_wait` on it agrees with [`Child::poll`].
    pub child: std::process::Child,
    grace: Grace,
    status: Option<ExitStatus>,
    sent: Vec<&'static str>,
}

impl Child {
    /// Starts `cmd` as the child `name` (stopped with [`Grace::default`]).
    pub fn spawn(name: &str, cmd: &mut Command) -> Result<Child> {
        // The child starts with SIGINT, SIGTERM and SIGQUIT at their default action and
        // unblocked, whatever this process inherited: a background job of a non-interactive
        // shell (train.sh's `kohonav launch ... &`) starts with SIGINT ignored, passes that on,
        // and a shell child cannot even trap it, so the stop's SIGINT would not reach it.
        // SAFETY: between fork and exec the closure calls only async-signal-safe functions
        // (sigemptyset, sigprocmask, signal) on memory of its own stack.
        unsafe {
            cmd.pre_exec(|| {
                let mut none: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut none);
                libc::sigprocmask(libc::SIG_SETMASK, &none, std::ptr::null_mut());
                for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGQUIT] {
                    libc::signal(sig, libc::SIG_DFL);
                }
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|source| Error::Start {
            program: PathBuf::from(cmd.get_program()),
            source,
        })?;
        Ok(Child {
            name: name.to_string(),
            child,
            grace: Grace::default(),
            status: None,
            sent: Vec::new(),
        })
    }

    /// The grace periods [`Child::stop`] gives this child.
    pub fn with_grace(mut self, grace: Grace) -> Child {
        self.grace = grace;
        self
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its exit status, once it has exited (reaped on the first look after the exit).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    pub fn running(&mut self) -> bool {
        self.poll().is_none()
    }

    /// Sends `sig` if the child still runs (recorded in [`Child::sent`]); whether it was sent.
    pub fn signal(&mut self, sig: Signal) -> bool {
        if self.poll().is_some() {
            return false;
        }
        let Ok(pid) = libc::pid_t::try_from(self.child.id()) else {
            return false;
        };
        // SAFETY: kill(2) on our own child, which is not reaped yet (poll() saw it running),
        // so the pid cannot have been reused.
        unsafe {
            libc::kill(pid, sig.raw());
        }
        self.sent.push(sig.name());
        true
    }

    /// Waits up to `timeout` for the child to exit; its status if it did.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(POLL);
        }
    }

    /// SIGINT (what Ctrl-C sends), then up to `timeout` for the exit.
    pub fn interrupt(&mut self, timeout: Duration) -> Option<ExitStatus> {
        self.signal(Signal::Int);
        self.wait_timeout(timeout)
    }

    /// SIGKILL and reap: no handler runs. Its exit status.
    pub fn kill(&mut self) -> Option<ExitStatus> {
        if self.signal(Signal::Kill) {
            self.status = self.child.wait().ok();
        }
        self.status
    }

    /// SIGINT, then SIGTERM after the grace's `sigterm_after`, then SIGKILL after its
    /// `sigkill_after`; returns once the child is reaped. Nothing is sent to one that exited.
    pub fn stop(&mut self) -> Option<ExitStatus> {
        for (sig, wait) in [
            (Signal::Int, self.grace.sigterm_after),
            (Signal::Term, self.grace.sigkill_after),
        ] {
            self.signal(sig);
            if let Some(s) = self.wait_timeout(wait) {
                return Some(s);
            }
        }
        self.kill()
    }

    /// The signals sent to it so far, in order.
    pub fn sent(&self) -> &[&'static str] {
        &self.sent
    }

    /// How it ended, as far as known (nothing is polled: see [`Child::poll`]).
    pub fn exit(&self) -> Exit {
        use std::os::unix::process::ExitStatusExt;
        Exit {
            name: self.name.clone(),
            code: self.status.and_then(|s| s.code()),
            signal: self.status.and_then(|s| s.signal()),
            sent: self.sent.clone(),
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// [`Child::stop`] on each child, one after another in the order given (a launcher stops its
/// nodes in the reverse of their start order: pass `children.iter_mut().rev()`).
pub fn stop_in_order<'a>(children: impl IntoIterator<Item = &'a mut Child>) {
    for c in children {
        c.stop();
    }
}

/// How a child ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Exit {
    pub name: String,
    /// Its exit status, if it exited.
    pub code: Option<i32>,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// What was sent to stop it (nothing if it stopped by itself).
    pub sent: Vec<&'static str>,
}

impl Exit {
    /// Exited with status 0, without SIGTERM or SIGKILL.
    pub fn ok(&self) -> bool {
        self.code == Some(0) && self.sent.iter().all(|s| *s == "SIGINT")
    }
}

impl fmt::Display for Exit {
    /// `controller: exit status 0 after SIGINT`, `simulator: FAILED: killed by SIGKILL (9)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.name)?;
        if !self.ok() {
            write!(f, "FAILED: ")?;
        }
        match (self.code, self.signal) {
            (Some(c), _) => write!(f, "exit status {c}")?,
            (None, Some(s)) => write!(f, "killed by {} ({s})", signal_name(s))?,
            (None, None) => write!(f, "exit unknown")?,
        }
        if !self.sent.is_empty() {
            write!(f, " after {}", self.sent.join(", "))?;
        }
        Ok(())
    }
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_interrupt(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Catches SIGINT and SIGTERM for the rest of the process; the returned function tells whether
/// one came. For a supervising command (`kohonav launch`); a library caller keeps its own.
pub fn catch_interrupts() -> fn() -> bool {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(sig, on_interrupt as *const () as libc::sighandler_t);
        }
    }
    || INTERRUPTED.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(name: &str, script: &str) -> Child {
        Child::spawn(name, Command::new("sh").args(["-c", script])).unwrap()
    }

    fn quick(grace_s: f64) -> Grace {
        let d = Duration::from_secs_f64(grace_s);
        Grace {
            sigterm_after: d,
            sigkill_after: d,
        }
    }

    /// A fresh directory for one test's files.
    fn test_dir(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("kohonav-supervisor-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A shell that sets `trap`, then creates `ready`, then waits forever.
    fn trapping(name: &str, trap: &str, ready: &Path) -> Child {
        let script = format!(
            "{trap}\n: > '{}'\nwhile :; do sleep 0.02; done",
            ready.display()
        );
        sh(name, &script)
    }

    /// Waits until the child made `ready` (it has set its trap): a signal sent to a shell
    /// still starting would meet the default action (under load a 0.1 s sleep was too short).
    fn wait_ready(ready: &Path) {
        let end = Instant::now() + Duration::from_secs(60);
        while !ready.exists() {
            assert!(
                std::time::Instant::now() < end,
                "{} never came",
                ready.display()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn a_child_that_stops_on_sigint_gets_nothing_else() {
        let dir = test_dir("sigint");
        let ready = dir.join("ready");
        let mut c = trapping("server", "trap 'exit 0' INT", &ready).with_grace(quick(5.0));
        wait_ready(&ready);
        let s = c.stop().expect("reaped");
        assert!(s.success(), "{s}");
        let e = c.exit();
        assert_eq!(e.sent, ["SIGINT"]);
        assert!(e.ok());
        assert_eq!(e.to_string(), "server: exit status 0 after SIGINT");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A background job of a non-interactive shell starts with SIGINT ignored (seen: a cold CI
    /// run started with `setsid ... &` failed 4 stop tests): the child must not inherit that.
    #[test]
    fn a_child_stops_on_sigint_even_when_this_process_ignores_it() {
        let dir = test_dir("ignored");
        let ready = dir.join("ready");
        // SAFETY: sets and restores this process's SIGINT disposition; no handler involved.
        let old = unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) };
        let mut c = trapping("server", "trap 'exit 0' INT", &ready).with_grace(quick(5.0));
        unsafe { libc::signal(libc::SIGINT, old) };
        wait_ready(&ready);
        let s = c.stop().expect("reaped");
        assert!(s.success(), "{s}");
        assert_eq!(c.exit().sent, ["SIGINT"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_child_deaf_to_sigint_gets_sigterm_then_one_deaf_to_both_sigkill() {
        let dir = test_dir("deaf");
        let (r1, r2) = (dir.join("deaf"), dir.join("deafer"));
        let mut deaf = trapping("deaf", "trap '' INT", &r1).with_grace(quick(0.2));
        let mut deafer = trapping("deafer", "trap '' INT TERM", &r2).with_grace(quick(0.2));
        wait_ready(&r1);
        wait_ready(&r2);
        deaf.stop();
        deafer.stop();
        let (e1, e2) = (deaf.exit(), deafer.exit());
        assert_eq!(e1.sent, ["SIGINT", "SIGTERM"]);
        assert_eq!(e1.signal, Some(libc::SIGTERM));
        assert_eq!(
            e1.to_string(),
            "deaf: FAILED: killed by SIGTERM (15) after SIGINT, SIGTERM"
        );
        assert_eq!(e2.sent, ["SIGINT", "SIGTERM", "SIGKILL"]);
        assert_eq!(e2.signal, Some(libc::SIGKILL));
        assert!(!e2.ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_exit_code_is_reported_and_an_exited_child_is_sent_nothing() {
        let mut c = sh("bad", "exit 3");
        let s = c.wait_timeout(Duration::from_secs(10)).expect("exited");
        assert_eq!(s.code(), Some(3));
        c.stop();
        assert!(c.sent().is_empty());
        assert_eq!(c.exit().to_string(), "bad: FAILED: exit status 3");
        assert!(!c.signal(Signal::Term), "a reaped child is not signalled");
    }

    #[test]
    fn a_dropped_child_is_killed_and_reaped() {
        let c = sh("orphan", "sleep 30");
        let pid = c.pid();
        drop(c);
        // Reaped: no zombie left under this pid.
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "process {pid} still there after the drop"
        );
    }

    #[test]
    fn children_are_stopped_one_after_another_in_the_order_given() {
        let dir = test_dir("order");
        let order = dir.join("order");
        let names = ["first", "second", "third"];
        let mut children: Vec<Child> = names
            .iter()
            .map(|n| {
                let trap = format!("trap 'echo {n} >> {}; exit 0' INT", order.display());
                trapping(n, &trap, &dir.join(n))
            })
            .collect();
        for n in names {
            wait_ready(&dir.join(n));
        }
        stop_in_order(children.iter_mut().rev());
        let got = std::fs::read_to_string(&order).unwrap();
        assert_eq!(got, "third\nsecond\nfirst\n");
        assert!(children.iter().all(|c| c.exit().ok()));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn logs_go_to_their_files_and_failures_name_the_path() {
        let dir =
            std::env::temp_dir().join(format!("kohonav-supervisor-logs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let (err, out) = (dir.join("n.log"), dir.join("n.out"));
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo to-out; echo to-err >&2"]);
        log_to(&mut cmd, Some(&err), Some(&out)).unwrap();
        let mut c = Child::spawn("n", &mut cmd).unwrap();
        assert!(c.wait_timeout(Duration::from_secs(10)).unwrap().success());
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "to-out\n");
        assert_eq!(std::fs::read_to_string(&err).unwrap(), "to-err\n");

        let missing = dir.join("no/such/dir/n.log");
        let e = log_to(&mut Command::new("true"), Some(&missing), None).unwrap_err();
        assert!(
            e.to_string()
                .starts_with(&format!("creating {}: ", missing.display())),
            "{e}"
        );
        let e = Child::spawn("x", &mut Command::new(dir.join("no-such-program"))).unwrap_err();
        assert!(
            e.to_string().contains("starting ") && e.to_string().contains("no-such-program"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
