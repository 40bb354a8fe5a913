//! A node started by a launcher ends with it, `kill -9` of the launcher included
//! (formation.sh passes `--launcher-pid $$` to every node it starts).
//!
//! A launcher killed by SIGKILL runs no trap, so it cannot stop its nodes; before this,
//! `lmi-tool-node` (which serves until stopped) was left running with parent 1, and the
//! others lingered until their own timeouts. Two mechanisms, because the launcher is not
//! always the node's direct parent (a bash subshell or `ip netns exec` may sit between):
//! - the launcher is the direct parent: the kernel's parent-death signal
//!   (`prctl(PR_SET_PDEATHSIG, SIGTERM)`), armed first and then checked against
//!   `getppid()`, which closes the race of a parent that died before it was armed;
//! - otherwise: a thread that looks at the launcher every [`WATCH_EVERY`] (gone, or a
//!   zombie, or another process under a reused pid: its start time changed).
//!
//! Either way the node gets SIGTERM, as from a launcher's orderly stop: the recorder
//! and the live view finish their work on it, the others end by its default action.
//! Without `--launcher-pid` nothing is armed: a node started by hand (`nohup auv.sh 1 &`)
//! outlives the shell that started it, as any program does.

use std::time::Duration;

/// How often the watch thread looks at a launcher that is not the direct parent.
pub const WATCH_EVERY: Duration = Duration::from_millis(250);

/// `--launcher-pid PID`, flattened into each node's arguments.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct LauncherArgs {
    /// End (SIGTERM) when process PID ends, even by kill -9: formation.sh passes its own
    /// pid, so that no node outlives it. Without it the node runs on its own.
    #[arg(long, value_name = "PID")]
    pub launcher_pid: Option<u32>,
}

impl LauncherArgs {
    /// Arms the watch on the launcher, if one is given; Err: the launcher is already gone
    /// (the node should not start). Call first thing in `main`, before any thread exists.
    pub fn arm(&self, log: impl Fn(&str) + Send + 'static) -> Result<(), String> {
        match self.launcher_pid {
            Some(pid) => end_with(pid, log),
            None => Ok(()),
        }
    }
}

/// The start time of process `pid` (clock ticks since boot, field 22 of /proc/PID/stat),
/// None if it is gone or a zombie (a launcher killed by SIGKILL stays a zombie until its
/// own parent reaps it, and `kill(pid, 0)` still succeeds on a zombie).
pub fn live_start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: split after it.
    let after = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = after.split_whitespace().collect();
    // fields[0] is field 3 (the state); field 22 is fields[19].
    if matches!(fields.first(), Some(&"Z") | Some(&"X") | Some(&"x")) {
        return None;
    }
    fields.get(19)?.parse().ok()
}

/// Whether process `pid` still is the process whose start time was `started`.
pub fn still_running(pid: u32, started: u64) -> bool {
    live_start_time(pid) == Some(started)
}

fn end_with(pid: u32, log: impl Fn(&str) + Send + 'static) -> Result<(), String> {
    let Some(started) = live_start_time(pid) else {
        return Err(format!("--launcher-pid {pid}: no such running process (the launcher is gone); not starting"));
    };
    // SAFETY: prctl and getppid have no memory effects on this process.
    let direct = unsafe {
        libc::prctl(
            libc::PR_SET_PDEATHSIG,
            libc::SIGTERM as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        ) == 0
            && libc::getppid() as u32 == pid
    };
    if direct {
        // Armed while the launcher was our parent: its death now sends SIGTERM. (Had it
        // died before the prctl, getppid() would name another process.)
        return Ok(());
    }
    // Not the direct parent: the parent-death signal would fire when an intermediate
    // process (a subshell) ends, which says nothing about the launcher. Disarm; watch.
    // SAFETY: as above.
    unsafe {
        libc::prctl(
            libc::PR_SET_PDEATHSIG,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
            0 as libc::c_ulong,
        );
    }
    std::thread::Builder::new()
        .name("launcher-watch".into())
        .spawn(move || loop {
            std::thread::sleep(WATCH_EVERY);
            if !still_running(pid, started) {
                log(&format!("the launcher (pid {pid}) is gone: stopping"));
                // SAFETY: kill(2) of this process with SIGTERM, its orderly stop.
                unsafe {
                    libc::kill(libc::getpid(), libc::SIGTERM);
                }
                return;
            }
        })
        .map(|_| ())
        .map_err(|e| format!("--launcher-pid {pid}: cannot start the thread that watches it: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_is_running_and_a_reaped_child_is_not() {
        let me = std::process::id();
        let t = live_start_time(me).expect("this process is alive");
        assert!(still_running(me, t));
        assert!(!still_running(me, t + 1), "a reused pid has another start time");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        // Exited but not reaped: a zombie, which counts as gone.
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while live_start_time(pid).is_some() && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(live_start_time(pid), None, "a zombie is gone");
        assert!(std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok(), "…while it is still a zombie");
        child.wait().unwrap();
        assert_eq!(live_start_time(pid), None);
    }
}
