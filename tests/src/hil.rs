//! Host side of the hardware-in-the-loop suite (`tests/tests/hil_vcan.rs`): the initramfs
//! (a `newc` cpio archive, written here so no `cpio`/`gzip` tooling is needed — the kernel
//! accepts an uncompressed one), the guest's `/init`, and the parsing of the serial console
//! into results and a summary table.

use std::collections::BTreeSet;
use std::fmt::Write as _;

/// A `newc` cpio archive being built. Directories are added for every parent path
/// automatically (the kernel's unpacker does not create them).
#[derive(Debug, Default)]
pub struct Initramfs {
    out: Vec<u8>,
    dirs: BTreeSet<String>,
    files: BTreeSet<String>,
    ino: u32,
}

impl Initramfs {
    /// An empty archive.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    fn entry(&mut self, name: &str, mode: u32, data: &[u8]) {
        self.ino += 1;
        let name_len = name.len() + 1;
        let _ = write!(
            HexSink(&mut self.out),
            "070701{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}",
            self.ino,
            mode,
            0,
            0,
            1,
            0,
            data.len(),
            0,
            0,
            0,
            0,
            name_len,
            0
        );
        self.out.extend_from_slice(name.as_bytes());
        self.out.push(0);
        self.pad();
        self.out.extend_from_slice(data);
        self.pad();
    }

    fn pad(&mut self) {
        while !self.out.len().is_multiple_of(4) {
            self.out.push(0);
        }
    }

    fn parents(&mut self, path: &str) {
        let mut acc = String::new();
        let parts: Vec<&str> = path.split('/').filter(|p| !p.is_empty()).collect();
        for p in &parts[..parts.len().saturating_sub(1)] {
            if !acc.is_empty() {
                acc.push('/');
            }
            acc.push_str(p);
            if self.dirs.insert(acc.clone()) {
                let name = acc.clone();
                self.entry(&name, 0o040_755, &[]);
            }
        }
    }

    /// A directory (and its parents).
    pub fn dir(&mut self, path: &str) {
        let p = path.trim_matches('/');
        self.parents(&format!("{p}/x"));
    }

    /// A regular file with permission bits `perm` (e.g. `0o755`). A path added again is
    /// skipped (binaries share their shared libraries).
    pub fn file(&mut self, path: &str, perm: u32, data: &[u8]) {
        let p = path.trim_start_matches('/');
        if !self.files.insert(p.to_string()) {
            return;
        }
        self.parents(p);
        self.entry(p, 0o100_000 | (perm & 0o7777), data);
    }

    /// The finished archive (with the `TRAILER!!!` entry).
    #[must_use]
    pub fn finish(mut self) -> Vec<u8> {
        self.entry("TRAILER!!!", 0, &[]);
        while !self.out.len().is_multiple_of(512) {
            self.out.push(0);
        }
        self.out
    }
}

struct HexSink<'a>(&'a mut Vec<u8>);

impl std::fmt::Write for HexSink<'_> {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.extend_from_slice(s.as_bytes());
        Ok(())
    }
}

/// The guest's `/init`: mount, load the CAN modules, bring up `vcan0` as a classic bus (MTU 16)
/// and `vcan1` as CAN FD (MTU 72), run the suite with the scenarios named by `hil.only=` on the
/// kernel command line, power off. `guest_args` are appended to the suite's command line.
#[must_use]
pub fn init_script(modules: &[&str], guest_args: &str) -> String {
    format!(
        r#"#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin:/usr/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev; mount -t tmpfs tmp /tmp
echo "HIL-VM booted: $(uname -r)"
for m in {mods}; do insmod /lib/modules/$m.ko || echo "HIL-VM insmod $m failed"; done
# vcan delivers every frame to the local sockets through the kernel's per-CPU input backlog
# (netif_rx), which drops silently beyond netdev_max_backlog (1000). Under the malformed-traffic
# flood a slow TCG guest overflowed it: SYNCs the runner had sent never reached the drives or
# candump (1483 of 1550 rounds on the wire, no socket overflow). A real bus has no such queue;
# the rig gives it room for every frame of a run, and the suite checks it dropped none.
echo 1000000 > /proc/sys/net/core/netdev_max_backlog
if ip link add dev vcan0 type vcan && ip link set vcan0 mtu 16 && ip link set up vcan0 \
   && ip link add dev vcan1 type vcan && ip link set up vcan1; then
  echo "HIL-VM buses: vcan0 mtu $(cat /sys/class/net/vcan0/mtu), vcan1 mtu $(cat /sys/class/net/vcan1/mtu)"
  only=$(sed -n 's/.*hil\.only=\([^ ]*\).*/\1/p' /proc/cmdline)
  /bin/toptrack-hil-guest --buses vcan0,vcan1 --only "${{only:-all}}" {guest_args}
else
  echo "HIL-VM vcan FAILED"
  echo "HIL FAIL"
fi
echo "HIL-VM DONE"
poweroff -f
"#,
        mods = modules.join(" ")
    )
}

/// What the console showed.
#[derive(Debug, Clone, Default)]
pub struct Console {
    /// The guest printed its boot line.
    pub booted: bool,
    /// The buses line (`vcan0 mtu 16, vcan1 mtu 72`).
    pub buses: Option<String>,
    /// One JSON object per scenario.
    pub results: Vec<serde_json::Value>,
    /// `Some(true)` for `HIL PASS`, `Some(false)` for `HIL FAIL`, `None` if neither appeared.
    pub verdict: Option<bool>,
    /// `HIL-RESULT` lines that were not valid JSON.
    pub bad_lines: Vec<String>,
}

/// Parse the serial console (or the native run's stdout).
#[must_use]
pub fn parse_console(text: &str) -> Console {
    let mut c = Console::default();
    for raw in text.lines() {
        let line = raw.trim_end_matches('\r').trim();
        // The console's first line carries terminal escapes before the text: match anywhere.
        let after = |tag: &str| line.find(tag).map(|i| &line[i + tag.len()..]);
        if after("HIL-VM booted").is_some() {
            c.booted = true;
        } else if let Some(b) = after("HIL-VM buses: ") {
            c.buses = Some(b.to_string());
        } else if let Some(j) = after("HIL-RESULT ") {
            match serde_json::from_str(j) {
                Ok(v) => c.results.push(v),
                Err(_) => c.bad_lines.push(line.to_string()),
            }
        } else if line == "HIL PASS" {
            c.verdict = Some(true);
        } else if line == "HIL FAIL" {
            c.verdict = Some(false);
        }
    }
    c
}

fn fmt_opt(v: &serde_json::Value, digits: usize) -> String {
    match v.as_f64() {
        Some(x) if v.is_u64() || v.is_i64() => format!("{x:.0}"),
        Some(x) => format!("{x:.digits$}"),
        None => "-".into(),
    }
}

/// The summary table: scenario, protocol, result, key figures.
#[must_use]
pub fn summary_table(results: &[serde_json::Value]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| # | scenario | protocol | result | max hold error [rad] | stop → safe state [cycles] | exit | trigger | dropped | figures |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        let runner = &r["runner"];
        let wire = &r["wire"];
        let mut fig = Vec::new();
        if let Some(e) = r["max_error_rad"].as_f64() {
            // The TOPT runs; the nominal one against simulate's figure.
            let versus = r["simulated_max_error_rad"]
                .as_f64()
                .map(|sim| format!(" vs simulate {sim:.5} ({:+.2} %)", (e - sim) / sim * 100.0))
                .unwrap_or_default();
            fig.push(format!(
                "max error {e:.5} rad{versus}, {} runner cycles ({} on a stale state, {} waited for the robot), robot {:.0} µs/round (max {:.0})",
                fmt_opt(&runner["cycles"], 0),
                fmt_opt(&r["stale_rounds"], 0),
                fmt_opt(&r["lockstep_waits"], 0),
                r["robot"]["round_us_mean"].as_f64().unwrap_or(f64::NAN),
                r["robot"]["round_us_max"].as_f64().unwrap_or(f64::NAN)
            ));
        }
        if let Some(n) = wire["reordered"].as_u64()
            && n > 0
        {
            fig.push(format!(
                "capture lines ≤ {:.1} ms out of time order ({n}, sorted)",
                wire["max_reorder_us"].as_f64().unwrap_or(f64::NAN) / 1e3
            ));
        }
        if let Some(t) = wire["max_torque_ratio"].as_f64() {
            fig.push(format!("|τ|/limit {t:.3}"));
        }
        if let Some(m) = wire["max_rx_per_round"].as_array()
            && m.iter().any(|v| v.as_u64().unwrap_or(0) > 64)
        {
            let v: Vec<String> = m.iter().map(|v| fmt_opt(v, 0)).collect();
            fig.push(format!("≤ {} frames to read in one round", v.join("/")));
        }
        if let Some(ms) = wire["drive_timeout_emcy_ms"].as_array()
            && ms.iter().any(|m| !m.is_null())
        {
            let v: Vec<String> = ms.iter().map(|m| fmt_opt(m, 0)).collect();
            fig.push(format!("drive timeout EMCY after {} ms", v.join("/")));
        }
        if let Some(c) = runner["counters"].as_array() {
            for bus in c {
                let iface = bus[0].as_str().unwrap_or("?");
                let get = |k: &str| {
                    bus[1]
                        .as_array()
                        .and_then(|kv| kv.iter().find(|p| p[0] == k))
                        .map_or("-".into(), |p| fmt_opt(&p[1], 0))
                };
                let (d, u, e) = (get("bad_dlc"), get("unknown_ids"), get("error_frames"));
                if [&d, &u, &e]
                    .iter()
                    .any(|x| x.as_str() != "0" && x.as_str() != "-")
                {
                    fig.push(format!(
                        "{iface}: bad DLC {d}, unknown ids {u}, error frames {e}"
                    ));
                }
                let (hits, refused) = (get("rx_budget_hits"), get("rounds_failed"));
                if [&hits, &refused]
                    .iter()
                    .any(|x| x.as_str() != "0" && x.as_str() != "-")
                {
                    fig.push(format!(
                        "{iface}: poll budget hit {hits}×, {refused} rounds refused by the kernel"
                    ));
                }
            }
        }
        if let Some(n) = r["wire"]["kernel_backlog_drops"].as_u64()
            && n > 0
        {
            fig.push(format!("guest kernel input backlog dropped {n} frames"));
        }
        if let Some(f) = r["failures"].as_array()
            && !f.is_empty()
        {
            fig.push(format!("FAILURES: {}", serde_json::Value::Array(f.clone())));
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            fmt_opt(&r["issue"], 0),
            r["scenario"].as_str().unwrap_or("?"),
            r["protocol"].as_str().unwrap_or("?"),
            if r["pass"].as_bool() == Some(true) {
                "PASS"
            } else {
                "FAIL"
            },
            fmt_opt(&r["max_hold_error_rad"], 5),
            fmt_opt(&r["stop_latency_rounds"], 0),
            fmt_opt(&runner["exit_code"], 0),
            runner["trigger"].as_str().unwrap_or("-"),
            fmt_opt(&r["dropped_answers"], 0),
            fig.join("; ")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The archive is a valid `newc` stream: magic, 4-byte alignment, parents before children,
    /// the trailer last — checked by reading it back field by field.
    #[test]
    fn initramfs_reads_back() {
        let mut a = Initramfs::new();
        a.file("/bin/busybox", 0o755, b"\x7fELF....");
        a.file("lib/modules/vcan.ko", 0o644, b"mod");
        a.dir("tmp");
        let bytes = a.finish();
        assert_eq!(bytes.len() % 512, 0);
        let mut at = 0;
        let mut names = Vec::new();
        loop {
            let h = std::str::from_utf8(&bytes[at..at + 110]).unwrap();
            assert_eq!(&h[..6], "070701", "magic at {at}");
            let field = |i: usize| u32::from_str_radix(&h[6 + 8 * i..14 + 8 * i], 16).unwrap();
            let (mode, size, namesize) = (field(1), field(6) as usize, field(11) as usize);
            let name = std::str::from_utf8(&bytes[at + 110..at + 110 + namesize - 1]).unwrap();
            names.push((name.to_string(), mode));
            at = (at + 110 + namesize).next_multiple_of(4);
            let data = &bytes[at..at + size];
            if name == "bin/busybox" {
                assert_eq!(data, b"\x7fELF....");
                assert_eq!(mode, 0o100_755);
            }
            at = (at + size).next_multiple_of(4);
            if name == "TRAILER!!!" {
                break;
            }
        }
        let order: Vec<&str> = names.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            order,
            [
                "bin",
                "bin/busybox",
                "lib",
                "lib/modules",
                "lib/modules/vcan.ko",
                "tmp",
                "TRAILER!!!"
            ]
        );
        assert_eq!(names[0].1, 0o040_755);
    }

    #[test]
    fn console_parses_results_and_verdict() {
        let text = "noise\r\n\x1bc\x1b[?7lHIL-VM booted: 6.1\r\nHIL-VM buses: vcan0 mtu 16, vcan1 mtu 72\r\n\
                    HIL-RESULT {\"scenario\":\"nominal\",\"issue\":1,\"protocol\":\"cia402\",\"pass\":true,\"runner\":{},\"wire\":{\"reordered\":3,\"max_reorder_us\":2500}}\r\n\
                    HIL-RESULT {broken\r\nHIL PASS\r\n";
        let c = parse_console(text);
        assert!(c.booted);
        assert_eq!(c.buses.as_deref(), Some("vcan0 mtu 16, vcan1 mtu 72"));
        assert_eq!(c.results.len(), 1);
        assert_eq!(c.bad_lines.len(), 1);
        assert_eq!(c.verdict, Some(true));
        let t = summary_table(&c.results);
        assert!(t.contains("| 1 | nominal | cia402 | PASS |"), "{t}");
        assert!(
            t.contains("capture lines ≤ 2.5 ms out of time order (3, sorted)"),
            "{t}"
        );
        assert_eq!(parse_console("HIL FAIL").verdict, Some(false));
        assert_eq!(parse_console("kernel panic").verdict, None);
    }
}
