//! Every accepted file runs in bounded memory and time, and what is too
//! big is refused with its limit stated (issue 29 item 3). Each case runs
//! the real binary; its peak resident set comes from the kernel
//! (`wait4`'s `ru_maxrss`, which also holds this process's own peak at the
//! spawn, so nothing large is kept here) and its time from the wall clock. Before these
//! limits: a scenario with `settle = 1e9` or 1 000 segments of 600 s
//! aborted on a 100 TB / 61 GB allocation, 20 × 600 s took 3.08 GB, a
//! 1 M-segment script 2.98 GB, 20 000 objects did not finish in 40 s and
//! `bridge kin --iterations 1000000000` ran on past 20 s.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use standoff_tests::{binary, tmp};
use std::process::{Command, Stdio};
use std::time::Instant;

/// What one run of a binary did.
#[derive(Debug)]
struct Measured {
    code: Option<i32>,
    stderr: String,
    /// Peak resident set (MB).
    rss_mb: f64,
    secs: f64,
}

// The child is reaped by wait4 below, which also gives its rusage.
#[allow(clippy::zombie_processes)]
fn measured(name: &str, args: &[&str]) -> Measured {
    let t0 = Instant::now();
    let child =
        Command::new(binary(name)).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let mut stderr = child.stderr.unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let mut status = 0;
    // SAFETY: an rusage is plain old data; wait4 on our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child's, the pointers are to live locals.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4 failed");
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Measured {
        code,
        stderr: reader.join().unwrap(),
        rss_mb: usage.ru_maxrss as f64 / 1024.0,
        secs: t0.elapsed().as_secs_f64(),
    }
}

/// Exp. 6's file with its segments and settle replaced.
fn scenario(dir: &std::path::Path, name: &str, segments: &str, settle: &str) -> String {
    let text = std::fs::read_to_string(standoff_tests::workspace().join("scenarios/exp6.toml")).unwrap();
    let head = &text[..text.find("[[segment]]").unwrap()];
    let tail = &text[text.find("[[expect]]").unwrap()..];
    let head = head.replace("settle = 2.0", &format!("settle = {settle}"));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, format!("{head}{segments}\n{tail}")).unwrap();
    p.display().to_string()
}

fn segments(n: usize, duration: f64) -> String {
    (0..n)
        .map(|_| format!("[[segment]]\nrate = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = {duration}\n"))
        .collect()
}

fn refused(m: &Measured, what: &str, says: &str) {
    eprintln!("{what}: exit {:?}, {:.1} MB, {:.2} s: {}", m.code, m.rss_mb, m.secs, m.stderr.trim());
    assert_eq!(m.code, Some(2), "{what}: {m:?}");
    assert!(m.stderr.contains(says), "{what}: {}", m.stderr);
    assert!(
        !m.stderr.contains("panicked") && !m.stderr.contains("memory allocation"),
        "{what}: {}",
        m.stderr
    );
    assert!(m.rss_mb < 64.0, "{what}: {:.1} MB", m.rss_mb);
    assert!(m.secs < 10.0, "{what}: {:.1} s", m.secs);
}

#[test]
fn scenarios_too_long_are_refused_and_the_longest_accepted_runs_in_bounded_memory() {
    let dir = tmp("bounded-scenarios");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let run = |file: &str| measured("bridge", &["scenario", "--no-plots", "--out", out, "--file", file]);
    let f = scenario(&dir, "settle", &segments(1, 1.0), "1e9");
    refused(&run(&f), "settle = 1e9", "settle: 1000000000 must be in [0, 600] s");
    let f = scenario(&dir, "long", &segments(1000, 600.0), "2.0");
    refused(&run(&f), "1 000 segments of 600 s", "at most 240000 cycles");
    let f = scenario(&dir, "many", &segments(1001, 0.1), "2.0");
    refused(&run(&f), "1 001 segments", "1001 segments, at most 1000");
    // The longest accepted: 598 s of motion and 2 s of settling, both runs.
    let f = scenario(&dir, "longest", &segments(20, 29.9), "2.0");
    let m = run(&f);
    eprintln!(
        "the longest scenario (600 s, 2 × 240 000 cycles): exit {:?}, {:.1} MB, {:.1} s",
        m.code, m.rss_mb, m.secs
    );
    assert!(m.code == Some(0) || m.code == Some(1), "{m:?}");
    assert!(m.rss_mb < 400.0, "{:.1} MB", m.rss_mb);
}

#[test]
fn scripts_scenes_and_iteration_counts_beyond_their_caps_are_refused() {
    let dir = tmp("bounded-files");
    std::fs::create_dir_all(&dir).unwrap();
    // A 1 M-segment script (50 MB): refused by its size, unread.
    let big = dir.join("big.toml");
    let seg = "[[segment]]\nrate = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nduration = 0.5\n";
    // Written in pieces: the kernel counts this process's peak in the
    // child's `ru_maxrss` (the spawn shares our memory until it execs).
    let mut w = std::io::BufWriter::new(std::fs::File::create(&big).unwrap());
    for _ in 0..1_000_000 {
        std::io::Write::write_all(&mut w, seg.as_bytes()).unwrap();
    }
    drop(w);
    let m = measured(
        "hand-controller",
        &["--lcm-url", "udpm://239.255.76.67:18420?ttl=0", "--script", big.to_str().unwrap()],
    );
    refused(&m, "a 50 MB script", "more than the 1048576 bytes a script may be");
    // 10 001 segments in under 1 MiB: refused by their count.
    let many = dir.join("many.toml");
    let seg = "[[segment]]\nrate=[0,0,0,0,0,0,0]\nduration=0.5\n";
    std::fs::write(&many, seg.repeat(10_001)).unwrap();
    let m = measured(
        "hand-controller",
        &["--lcm-url", "udpm://239.255.76.67:18420?ttl=0", "--script", many.to_str().unwrap()],
    );
    refused(&m, "10 001 segments", "10001 segments, at most 10000");
    // A scene of 1 001 small objects: refused by their count.
    let text = controller::scene::builtin_text("rrc-lab").unwrap();
    let mut scene = text.to_owned();
    for i in 0..1001 {
        scene.push_str(&format!(
            "\n[[object]]\nname = \"b{i}\"\nkind = \"sphere\"\ncenter = [3.0, {}, 0.5]\nradius = 0.01\n",
            i as f64 * 0.03
        ));
    }
    let sf = dir.join("crowded.toml");
    std::fs::write(&sf, &scene).unwrap();
    let m = measured("bridge", &["detect", "--scene", sf.to_str().unwrap()]);
    refused(&m, "1 001 objects", "at most 1000");
    // An iteration budget past the cap: refused by the parser.
    let m = measured(
        "bridge",
        &[
            "kin",
            "--arm",
            "rrc-k1207i",
            "--pose",
            "2.5,0,1,0,0,0",
            "--phi",
            "0",
            "--iterations",
            "1000000000",
        ],
    );
    refused(&m, "--iterations 1e9", "1000000000 is not in 1..=100000");
}

/// A synthetic log of `n` statuses of the RRC at its home pose, each
/// answered by a command naming it (the replay answers every one).
fn replay_log(dir: &std::path::Path, n: i64) -> std::path::PathBuf {
    use standoff_lcm::codec::LcmType;
    use standoff_lcm::types::{ServoCommand, ServoStatus};
    let q = controller::model::ArmModel::load("rrc-k1207i").unwrap().home_q;
    let path = dir.join(format!("replay-{n}.lcmlog"));
    let mut w =
        standoff_lcm::log::LogWriter::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap()));
    let (mut status, mut cmd) = (ServoStatus::default(), ServoCommand::default());
    let mut buf = Vec::new();
    for k in 1..=n {
        let utime = 1_000_000 + k * 2500;
        status.sequence = k;
        status.utime = utime;
        status.state = ServoStatus::STATE_SERVOING;
        status.position = q.iter().copied().collect();
        status.velocity = vec![0.0; 7];
        status.command_sequence = k - 1;
        buf.clear();
        status.encode(&mut buf);
        w.write(utime, "STANDOFF_STATUS", &buf).unwrap();
        cmd.sequence = k;
        cmd.status_sequence = k;
        cmd.utime = utime;
        cmd.mode = ServoCommand::MODE_POSITION;
        cmd.position = status.position.clone();
        buf.clear();
        cmd.encode(&mut buf);
        w.write(utime + 100, "STANDOFF_COMMAND", &buf).unwrap();
    }
    w.flush().unwrap();
    path
}

#[test]
fn a_replayed_log_runs_in_memory_bounded_whatever_its_length() {
    // `bridge replay` held every recorded command of the log in a first
    // pass (a map from status to its bytes): its memory grew with the log.
    // It is one pass now, with a window of the last 64 statuses.
    let dir = tmp("bounded-replay");
    let run = |n: i64| {
        let log = replay_log(&dir, n);
        let m = measured("bridge", &["replay", log.to_str().unwrap(), "--scene", "rrc-lab", "--json"]);
        assert_eq!(m.code, Some(0), "{n} statuses: {}", m.stderr);
        // Every status answered and compared: the work was done.
        let out = Command::new(binary("bridge"))
            .args(["replay", log.to_str().unwrap(), "--scene", "rrc-lab", "--json"])
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["answered"].as_i64(), Some(n), "{v}");
        assert_eq!(v["statuses"].as_i64(), Some(n), "{v}");
        let _ = std::fs::remove_file(&log);
        m
    };
    let (short, long) = (run(2_000), run(200_000));
    eprintln!(
        "replay: 2 000 statuses {:.1} MB, {:.2} s; 200 000 statuses {:.1} MB, {:.2} s",
        short.rss_mb, short.secs, long.rss_mb, long.secs
    );
    assert!(
        long.rss_mb < short.rss_mb + 8.0,
        "{:.1} MB for 200 000 against {:.1} MB",
        long.rss_mb,
        short.rss_mb
    );
}
