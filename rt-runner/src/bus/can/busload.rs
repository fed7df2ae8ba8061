//! Bus-load arithmetic: bits per frame (classic CAN and CAN FD, no stuffing and worst-case
//! stuffing) and the load of a joint → bus mapping at a cycle rate.
//!
//! Classic frame, 11-bit id, n data bytes (ISO 11898-1): SOF 1, id 11, RTR 1, IDE 1, r0 1,
//! DLC 4, data 8n, CRC 15, CRC delimiter 1, ACK 2, EOF 7, intermission 3 → `47 + 8n` bits;
//! stuffing applies to the 34 + 8n bits from SOF to the CRC, at most one stuff bit per 4 bits
//! after the first: `⌊(34 + 8n − 1)/4⌋` (Davis et al., *CAN schedulability analysis refuted*,
//! 2007, eq. 4). 29-bit ids add 20 bits (SRR, IDE, 18-bit id extension) to both.
//!
//! CAN FD, 11-bit id: arbitration phase at the nominal rate — SOF, id 11, RRS, IDE, FDF, res,
//! BRS = 17 bits, plus CRC delimiter, ACK 2, EOF 7, intermission 3 = 13 bits at the end; data
//! phase (at the data rate when BRS) — ESI, DLC 4, data 8n, stuff count 4, CRC 17 (n ≤ 16) or 21,
//! fixed stuff bits ⌈(4 + CRC)/4⌉; dynamic stuffing over SOF…data, worst case ⌊(22 + 8n − 1)/4⌋,
//! of which ⌊(17 − 1)/4⌋ = 4 fall in the arbitration phase.

use super::frames::fd_len_round_up;

/// Duration of one frame on the wire, split by bit rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameBits {
    /// bits at the nominal (arbitration) rate
    pub nominal: u32,
    /// bits at the data rate (zero for classic frames)
    pub data: u32,
}

impl core::ops::Add for FrameBits {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            nominal: self.nominal + o.nominal,
            data: self.data + o.data,
        }
    }
}

/// Bits of a classic frame with `n` (≤ 8) data bytes; `worst_stuffing` adds the maximum number
/// of stuff bits.
pub fn classic_frame_bits(n: usize, extended: bool, worst_stuffing: bool) -> FrameBits {
    let n = n.min(8) as u32;
    let ext = if extended { 20 } else { 0 };
    let stuffed_region = 34 + ext + 8 * n;
    let stuff = if worst_stuffing {
        (stuffed_region - 1) / 4
    } else {
        0
    };
    FrameBits {
        nominal: 47 + ext + 8 * n + stuff,
        data: 0,
    }
}

/// Bits of a CAN FD frame carrying `n` bytes (rounded up to a valid FD length). With
/// `brs = false` every bit is at the nominal rate.
pub fn fd_frame_bits(n: usize, extended: bool, worst_stuffing: bool, brs: bool) -> FrameBits {
    let len = fd_len_round_up(n).unwrap_or(64) as u32;
    let ext = if extended { 18 + 1 } else { 0 }; // id extension + SRR/r1 swap
    let arb = 17 + ext;
    let crc: u32 = if len <= 16 { 17 } else { 21 };
    let fixed_stuff = (4 + crc).div_ceil(4);
    let data_phase = 1 + 4 + 8 * len + 4 + crc + fixed_stuff;
    let tail = 13;
    let (arb_stuff, data_stuff) = if worst_stuffing {
        let total = (arb + 5 + 8 * len - 1) / 4;
        let a = (arb - 1) / 4;
        (a, total - a)
    } else {
        (0, 0)
    };
    if brs {
        FrameBits {
            nominal: arb + arb_stuff + tail,
            data: data_phase + data_stuff,
        }
    } else {
        FrameBits {
            nominal: arb + arb_stuff + tail + data_phase + data_stuff,
            data: 0,
        }
    }
}

/// A bus: nominal bit rate and, for CAN FD with bit-rate switch, the data bit rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusRate {
    /// nominal bit rate \[bit/s\]
    pub nominal_bps: u32,
    /// data-phase bit rate for CAN FD \[bit/s\]; `None` = classic bus
    pub data_bps: Option<u32>,
}

impl BusRate {
    /// Classic 1 Mbit/s.
    pub const CLASSIC_1M: Self = Self {
        nominal_bps: 1_000_000,
        data_bps: None,
    };
    /// CAN FD 1 Mbit/s arbitration, 5 Mbit/s data.
    pub const FD_1M_5M: Self = Self {
        nominal_bps: 1_000_000,
        data_bps: Some(5_000_000),
    };

    /// Time on the wire of `bits` \[s\].
    pub fn seconds(&self, bits: FrameBits) -> f64 {
        let d = self.data_bps.unwrap_or(self.nominal_bps);
        f64::from(bits.nominal) / f64::from(self.nominal_bps) + f64::from(bits.data) / f64::from(d)
    }

    /// Bits of a frame with `n` bytes on this bus (FD frames with BRS on an FD bus).
    pub fn frame_bits(&self, n: usize, worst_stuffing: bool) -> FrameBits {
        match self.data_bps {
            None => classic_frame_bits(n, false, worst_stuffing),
            Some(_) => fd_frame_bits(n, false, worst_stuffing, true),
        }
    }
}

/// Which drive protocol a bus load is computed for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadProtocol {
    /// CiA 402 CST: one SYNC per bus, per joint RPDO1 (4 B) and TPDO1 (6 B) + TPDO2 (4 B) on
    /// classic, or one 10-byte TPDO1 on FD.
    Cia402,
    /// MIT mode: per joint an 8-byte command and a 6-byte reply.
    Mit,
}

/// Payload sizes of one cycle on one bus with `joints` joints; returns how many were written.
pub fn cycle_payloads(p: LoadProtocol, joints: usize, fd: bool, out: &mut [usize]) -> usize {
    let mut k = 0;
    let mut push = |n: usize| {
        if k < out.len() {
            out[k] = n;
        }
        k += 1;
    };
    match p {
        LoadProtocol::Cia402 => {
            push(0); // SYNC
            for _ in 0..joints {
                push(4);
                if fd {
                    push(10);
                } else {
                    push(6);
                    push(4);
                }
            }
        }
        LoadProtocol::Mit => {
            for _ in 0..joints {
                push(8);
                push(6);
            }
        }
    }
    k
}

/// Load (fraction of the bus time, 1.0 = 100 %) of one bus carrying `joints` joints at `rate_hz`:
/// `(no stuffing, worst-case stuffing)`.
pub fn bus_load(p: LoadProtocol, joints: usize, bus: BusRate, rate_hz: f64) -> (f64, f64) {
    let mut sizes = [0usize; 1 + 3 * 64];
    let k = cycle_payloads(p, joints.min(64), bus.data_bps.is_some(), &mut sizes);
    let mut lo = FrameBits::default();
    let mut hi = FrameBits::default();
    for &n in &sizes[..k] {
        lo = lo + bus.frame_bits(n, false);
        hi = hi + bus.frame_bits(n, true);
    }
    (bus.seconds(lo) * rate_hz, bus.seconds(hi) * rate_hz)
}

/// Worst bus of a mapping: `joints_per_bus[b]` joints on bus `b` (all of rate `bus`); returns the
/// highest `(no stuffing, worst-case stuffing)` load over the buses.
pub fn mapping_load(
    p: LoadProtocol,
    joints_per_bus: &[usize],
    bus: BusRate,
    rate_hz: f64,
) -> (f64, f64) {
    joints_per_bus.iter().fold((0.0, 0.0), |(a, b), &j| {
        let (lo, hi) = bus_load(p, j, bus, rate_hz);
        (f64::max(a, lo), f64::max(b, hi))
    })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn classic_bit_counts() {
        assert_eq!(classic_frame_bits(0, false, false).nominal, 47);
        assert_eq!(classic_frame_bits(0, false, true).nominal, 55);
        assert_eq!(classic_frame_bits(8, false, false).nominal, 111);
        assert_eq!(classic_frame_bits(8, false, true).nominal, 135);
        assert_eq!(classic_frame_bits(8, true, true).nominal, 160); // 29-bit: 131 + 29 stuff
    }

    #[test]
    fn fd_bit_counts() {
        // 12-byte FD frame, BRS: 17 + 13 nominal; 1+4+96+4+17+6 = 128 data
        let b = fd_frame_bits(10, false, false, true);
        assert_eq!((b.nominal, b.data), (30, 128));
        let b = fd_frame_bits(64, false, true, true);
        assert_eq!(b.data, 1 + 4 + 512 + 4 + 21 + 7 + ((22 + 512 - 1) / 4 - 4));
    }

    #[test]
    fn six_joints_cst_do_not_fit_one_classic_bus() {
        let (lo, hi) = bus_load(LoadProtocol::Cia402, 6, BusRate::CLASSIC_1M, 1000.0);
        // SYNC 47 + 6·(79 + 95 + 79) = 1565 bits/ms; worst stuffing 55 + 6·(95 + 115 + 95) = 1885
        assert!(
            (lo - 1.565).abs() < 1e-9 && (hi - 1.885).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert!(lo > 1.0);
        // two buses of three joints fit (≤ 100 % even with worst-case stuffing), three buses of two
        // leave margin
        let (lo2, hi2) = mapping_load(LoadProtocol::Cia402, &[3, 3], BusRate::CLASSIC_1M, 1000.0);
        assert!(hi2 < 1.0, "{lo2} {hi2}");
        let (_, hi3) = mapping_load(
            LoadProtocol::Cia402,
            &[2, 2, 2],
            BusRate::CLASSIC_1M,
            1000.0,
        );
        assert!(hi3 < 0.7);
        // CAN FD 1/5 Mbit/s carries all six on one bus (the 1 Mbit/s arbitration phase dominates)
        let (_, hi_fd) = bus_load(LoadProtocol::Cia402, 6, BusRate::FD_1M_5M, 1000.0);
        assert!(hi_fd < 0.75, "{hi_fd}");
        // MIT mode: 6 · (111 + 95) = 1236 bits
        let (lo_m, _) = bus_load(LoadProtocol::Mit, 6, BusRate::CLASSIC_1M, 1000.0);
        assert!((lo_m - 1.236).abs() < 1e-9);
    }

    /// The table in rt-runner/CAN.md: `cargo test -p toptrack-rt busload_table -- --nocapture`.
    #[test]
    fn busload_table() {
        for (name, p) in [
            ("CiA 402 CST", LoadProtocol::Cia402),
            ("MIT", LoadProtocol::Mit),
        ] {
            for (bus_name, bus) in [
                ("classic 1M", BusRate::CLASSIC_1M),
                ("FD 1M/5M", BusRate::FD_1M_5M),
            ] {
                for map in [&[6usize][..], &[3, 3], &[2, 2, 2]] {
                    let (lo, hi) = mapping_load(p, map, bus, 1000.0);
                    std::println!(
                        "| {name} | {bus_name} | {map:?} | {:.1} % | {:.1} % |",
                        lo * 100.0,
                        hi * 100.0
                    );
                }
            }
        }
    }
}
