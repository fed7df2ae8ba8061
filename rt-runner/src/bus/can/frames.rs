//! The CAN frame value type shared by every protocol, the protocol error enum, and the
//! `candump -L` log format (parse and write), used by replay tests and the HIL capture checks.
//!
//! Everything here is pure: no I/O, no allocation.

use core::fmt;

/// Largest classic CAN payload in bytes.
pub const CAN_MAX_DLEN: usize = 8;
/// Largest CAN FD payload in bytes.
pub const CANFD_MAX_DLEN: usize = 64;
/// Flag in [`CanFrame::id`] marking a 29-bit (extended) identifier, as in SocketCAN's `can_id`.
pub const EFF_FLAG: u32 = 0x8000_0000;
/// Mask of a 29-bit identifier.
pub const EFF_MASK: u32 = 0x1FFF_FFFF;
/// Mask of an 11-bit identifier.
pub const SFF_MASK: u32 = 0x7FF;
/// Error-frame class bit (in the error frame's id) for "bus off" (linux/can/error.h `CAN_ERR_BUSOFF`).
pub const ERR_CLASS_BUSOFF: u32 = 0x0040;
/// Error-frame class bit for "controller problem" (`CAN_ERR_CRTL`).
pub const ERR_CLASS_CRTL: u32 = 0x0004;
/// Error-frame class bit for "controller restarted" (`CAN_ERR_RESTARTED`).
pub const ERR_CLASS_RESTARTED: u32 = 0x0100;

/// One CAN or CAN FD data frame. `Copy`, fixed size, no allocation.
///
/// `id` is the 11-bit identifier, or a 29-bit one with [`EFF_FLAG`] set. `len` is the payload
/// length in bytes (for FD one of 0..=8, 12, 16, 20, 24, 32, 48, 64); bytes past `len` are zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    /// Identifier (11-bit, or 29-bit with [`EFF_FLAG`]).
    pub id: u32,
    /// Payload; only the first `len` bytes are meaningful (the rest are zero).
    pub data: [u8; CANFD_MAX_DLEN],
    /// Payload length in bytes.
    pub len: u8,
    /// A CAN FD frame (sent with bit-rate switch on an FD bus).
    pub fd: bool,
}

impl CanFrame {
    /// A classic frame with `payload` (at most 8 bytes) on identifier `id`.
    pub fn new(id: u32, payload: &[u8]) -> Result<Self, CanError> {
        if payload.len() > CAN_MAX_DLEN {
            return Err(CanError::TooLong {
                len: payload.len() as u8,
                max: CAN_MAX_DLEN as u8,
            });
        }
        Ok(Self::raw(id, payload, payload.len(), false))
    }

    /// A CAN FD frame; the payload is zero-padded to the next valid FD length.
    pub fn new_fd(id: u32, payload: &[u8]) -> Result<Self, CanError> {
        let len = fd_len_round_up(payload.len()).ok_or(CanError::TooLong {
            len: payload.len().min(255) as u8,
            max: 64,
        })?;
        Ok(Self::raw(id, payload, len, true))
    }

    /// A classic frame if `fd` is false, an FD frame otherwise.
    pub fn with_fd(id: u32, payload: &[u8], fd: bool) -> Result<Self, CanError> {
        if fd {
            Self::new_fd(id, payload)
        } else {
            Self::new(id, payload)
        }
    }

    fn raw(id: u32, payload: &[u8], len: usize, fd: bool) -> Self {
        let mut data = [0u8; CANFD_MAX_DLEN];
        data[..payload.len()].copy_from_slice(payload);
        Self {
            id,
            data,
            len: len as u8,
            fd,
        }
    }

    /// The meaningful bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len).min(CANFD_MAX_DLEN)]
    }

    /// Whether the identifier is 29-bit.
    pub fn is_extended(&self) -> bool {
        self.id & EFF_FLAG != 0
    }

    /// The 11-bit identifier, or `None` for an extended frame.
    pub fn std_id(&self) -> Option<u16> {
        (!self.is_extended()).then_some((self.id & SFF_MASK) as u16)
    }

    /// Ok when the payload length is exactly `expected`, else [`CanError::Dlc`].
    pub fn expect_len(&self, expected: u8) -> Result<&[u8], CanError> {
        if self.len == expected {
            Ok(self.payload())
        } else {
            Err(CanError::Dlc {
                id: self.id,
                expected,
                got: self.len,
            })
        }
    }

    /// Ok when the payload length is at least `min`, else [`CanError::Dlc`].
    pub fn expect_min_len(&self, min: u8) -> Result<&[u8], CanError> {
        if self.len >= min {
            Ok(self.payload())
        } else {
            Err(CanError::Dlc {
                id: self.id,
                expected: min,
                got: self.len,
            })
        }
    }
}

/// The smallest valid CAN FD payload length ≥ `n`, or `None` beyond 64.
pub const fn fd_len_round_up(n: usize) -> Option<usize> {
    match n {
        0..=8 => Some(n),
        9..=12 => Some(12),
        13..=16 => Some(16),
        17..=20 => Some(20),
        21..=24 => Some(24),
        25..=32 => Some(32),
        33..=48 => Some(48),
        49..=64 => Some(64),
        _ => None,
    }
}

/// The 4-bit DLC code for a (valid) FD payload length.
pub const fn fd_len_to_dlc(len: usize) -> u8 {
    match len {
        0..=8 => len as u8,
        9..=12 => 9,
        13..=16 => 10,
        17..=20 => 11,
        21..=24 => 12,
        25..=32 => 13,
        33..=48 => 14,
        _ => 15,
    }
}

/// Which physical quantity an encoder refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Joint position.
    Position,
    /// Joint velocity.
    Velocity,
    /// Torque.
    Torque,
    /// Position gain.
    Kp,
    /// Velocity gain.
    Kd,
}

/// Errors of the pure protocol layer (encode/decode). `Copy`, with context.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CanError {
    /// Payload longer than the frame allows.
    TooLong {
        /// bytes offered
        len: u8,
        /// bytes allowed
        max: u8,
    },
    /// Wrong payload length (DLC) for this frame's protocol.
    Dlc {
        /// identifier of the offending frame
        id: u32,
        /// length the protocol requires (or the minimum)
        expected: u8,
        /// length received
        got: u8,
    },
    /// A frame whose identifier the decoder does not handle.
    UnexpectedId {
        /// identifier of the offending frame
        id: u32,
    },
    /// A non-finite input (NaN or ±∞) to an encoder; nothing is sent.
    NotFinite {
        /// which input
        what: Quantity,
    },
    /// Node id outside 1..=127 (CANopen) or a bad motor id.
    BadNode {
        /// the id
        node: u8,
    },
    /// A payload byte pattern the protocol does not define (e.g. an unknown SDO command).
    BadPayload {
        /// identifier of the offending frame
        id: u32,
        /// first byte
        byte0: u8,
    },
}

impl fmt::Display for CanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TooLong { len, max } => write!(f, "payload of {len} bytes exceeds {max}"),
            Self::Dlc { id, expected, got } => {
                write!(
                    f,
                    "frame 0x{id:03X}: length {got}, protocol requires {expected}"
                )
            }
            Self::UnexpectedId { id } => write!(f, "unexpected CAN id 0x{id:03X}"),
            Self::NotFinite { what } => write!(f, "non-finite {what:?} refused by the encoder"),
            Self::BadNode { node } => write!(f, "node id {node} out of range"),
            Self::BadPayload { id, byte0 } => {
                write!(
                    f,
                    "frame 0x{id:03X}: undefined payload (first byte 0x{byte0:02X})"
                )
            }
        }
    }
}

impl core::error::Error for CanError {}

/// What a CAN socket (or a log) can deliver: a data frame, a remote frame, or an error frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxFrame {
    /// A data frame (classic or FD).
    Data(CanFrame),
    /// A remote-transmission request.
    Remote {
        /// identifier (with [`EFF_FLAG`] if extended)
        id: u32,
        /// requested length
        len: u8,
    },
    /// An error frame: `class` is the `CAN_ERR_*` class mask from the id, `data` its 8 bytes.
    Error {
        /// error class bits (e.g. [`ERR_CLASS_BUSOFF`])
        class: u32,
        /// error details
        data: [u8; 8],
    },
}

// ---------------------------------------------------------------------------------------------
// candump -L
// ---------------------------------------------------------------------------------------------

/// One line of a `candump -L` log: `(1436509052.249713) vcan0 123#DEADBEEF`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogRecord<'a> {
    /// Timestamp in microseconds (as printed, usually since the epoch or since start).
    pub time_us: u64,
    /// Interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: RxFrame,
}

/// Why a `candump -L` line did not parse; `column` is the byte offset of the problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CandumpError {
    /// byte offset in the line
    pub column: u16,
    /// what was wrong
    pub kind: CandumpErrorKind,
}

/// The kinds of [`CandumpError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CandumpErrorKind {
    /// `(sec.usec)` missing or malformed.
    Timestamp,
    /// interface name missing
    Interface,
    /// identifier not 3 or 8 hex digits, or `#` missing
    Identifier,
    /// odd number of hex digits or a non-hex character in the data
    Data,
    /// more data than the frame type allows
    TooLong,
    /// unexpected text after the frame
    Trailing,
}

impl fmt::Display for CandumpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "candump line: {:?} at column {}", self.kind, self.column)
    }
}

impl core::error::Error for CandumpError {}

fn hex_val(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Parse one `candump -L` line (trailing newline allowed). Accepts classic (`123#11223344`),
/// extended (`12345678#…`), error frames (8 digits with `0x20000000` set), remote (`123#R`,
/// `123#R4`), FD (`123##<flags><data>`), the `_<dlc>` suffix of newer can-utils (ignored) and `.`
/// separators in the data.
pub fn parse_candump_line(line: &str) -> Result<LogRecord<'_>, CandumpError> {
    let line = line.trim_end_matches(['\n', '\r']);
    let b = line.as_bytes();
    let err = |column: usize, kind| CandumpError {
        column: column.min(u16::MAX as usize) as u16,
        kind,
    };

    // (sec.usec)
    if b.first() != Some(&b'(') {
        return Err(err(0, CandumpErrorKind::Timestamp));
    }
    let close = line.find(')').ok_or(err(0, CandumpErrorKind::Timestamp))?;
    let ts = &line[1..close];
    let (sec, frac) = ts
        .split_once('.')
        .ok_or(err(1, CandumpErrorKind::Timestamp))?;
    let sec: u64 = sec
        .parse()
        .map_err(|_| err(1, CandumpErrorKind::Timestamp))?;
    if frac.is_empty() || frac.len() > 9 || !frac.bytes().all(|c| c.is_ascii_digit()) {
        return Err(err(
            1 + ts.find('.').unwrap_or(0),
            CandumpErrorKind::Timestamp,
        ));
    }
    let mut frac_us: u64 = 0;
    for (i, c) in frac
        .bytes()
        .chain(core::iter::repeat(b'0'))
        .take(6)
        .enumerate()
    {
        let _ = i;
        frac_us = frac_us * 10 + u64::from(c - b'0');
    }
    let time_us = sec.saturating_mul(1_000_000).saturating_add(frac_us);

    // interface
    let rest = &line[close + 1..];
    let rest_off = close + 1;
    let rest_trim = rest.trim_start();
    let mut col = rest_off + (rest.len() - rest_trim.len());
    let sp = rest_trim
        .find(' ')
        .ok_or(err(col, CandumpErrorKind::Interface))?;
    let iface = &rest_trim[..sp];
    if iface.is_empty() {
        return Err(err(col, CandumpErrorKind::Interface));
    }
    col += sp + 1;
    let frame_txt = rest_trim[sp + 1..].trim_start();
    col += rest_trim[sp + 1..].len() - frame_txt.len();
    let (frame_txt, trailing) = match frame_txt.find(char::is_whitespace) {
        Some(i) => (&frame_txt[..i], &frame_txt[i..]),
        None => (frame_txt, ""),
    };
    // candump -L may append " R" / " T" (rx/tx marker) in some versions; accept one such word.
    let t = trailing.trim();
    if !(t.is_empty() || t == "R" || t == "T") {
        return Err(err(col + frame_txt.len(), CandumpErrorKind::Trailing));
    }

    let hash = frame_txt
        .find('#')
        .ok_or(err(col, CandumpErrorKind::Identifier))?;
    let id_txt = &frame_txt[..hash];
    let mut id: u32 = 0;
    if !(id_txt.len() == 3 || id_txt.len() == 8) {
        return Err(err(col, CandumpErrorKind::Identifier));
    }
    for c in id_txt.bytes() {
        id = (id << 4) | u32::from(hex_val(c).ok_or(err(col, CandumpErrorKind::Identifier))?);
    }
    let extended = id_txt.len() == 8;
    if !extended && id > SFF_MASK {
        return Err(err(col, CandumpErrorKind::Identifier));
    }
    let mut body = &frame_txt[hash + 1..];
    let mut bcol = col + hash + 1;

    let fd = body.starts_with('#');
    if fd {
        // ##<flags nibble><data>
        let flags = body.as_bytes().get(1).copied().and_then(hex_val);
        if flags.is_none() {
            return Err(err(bcol + 1, CandumpErrorKind::Data));
        }
        body = &body[2..];
        bcol += 2;
    } else if let Some(r) = body.strip_prefix(['R', 'r']) {
        let len = match r.as_bytes() {
            [] => 0,
            [c] if c.is_ascii_digit() && *c <= b'8' => c - b'0',
            _ => return Err(err(bcol + 1, CandumpErrorKind::Data)),
        };
        let id = if extended {
            (id & EFF_MASK) | EFF_FLAG
        } else {
            id
        };
        return Ok(LogRecord {
            time_us,
            iface,
            frame: RxFrame::Remote { id, len },
        });
    }
    // optional _<dlc> suffix (len8_dlc) on classic frames
    if !fd && let Some(u) = body.find('_') {
        body = &body[..u];
    }
    let max = if fd { CANFD_MAX_DLEN } else { CAN_MAX_DLEN };
    let mut data = [0u8; CANFD_MAX_DLEN];
    let mut n = 0usize;
    let mut hi: Option<u8> = None;
    for (i, c) in body.bytes().enumerate() {
        if c == b'.' && hi.is_none() {
            continue;
        }
        let v = hex_val(c).ok_or(err(bcol + i, CandumpErrorKind::Data))?;
        match hi.take() {
            None => hi = Some(v),
            Some(h) => {
                if n >= max {
                    return Err(err(bcol + i, CandumpErrorKind::TooLong));
                }
                data[n] = (h << 4) | v;
                n += 1;
            }
        }
    }
    if hi.is_some() {
        return Err(err(bcol + body.len(), CandumpErrorKind::Data));
    }

    const CAN_ERR_FLAG: u32 = 0x2000_0000;
    if extended && id & CAN_ERR_FLAG != 0 {
        let mut d8 = [0u8; 8];
        d8[..n.min(8)].copy_from_slice(&data[..n.min(8)]);
        return Ok(LogRecord {
            time_us,
            iface,
            frame: RxFrame::Error {
                class: id & !CAN_ERR_FLAG,
                data: d8,
            },
        });
    }
    let id = if extended {
        (id & EFF_MASK) | EFF_FLAG
    } else {
        id
    };
    let frame = if fd {
        let len = fd_len_round_up(n).ok_or(err(bcol, CandumpErrorKind::TooLong))?;
        CanFrame {
            id,
            data,
            len: len as u8,
            fd: true,
        }
    } else {
        CanFrame {
            id,
            data,
            len: n as u8,
            fd: false,
        }
    };
    Ok(LogRecord {
        time_us,
        iface,
        frame: RxFrame::Data(frame),
    })
}

/// Write one `candump -L` line (without newline) for `frame`, as can-utils prints it. FD frames
/// are written with the BRS flag (`##1`).
pub fn write_candump_line<W: fmt::Write>(
    w: &mut W,
    time_us: u64,
    iface: &str,
    frame: &RxFrame,
) -> fmt::Result {
    write!(
        w,
        "({}.{:06}) {} ",
        time_us / 1_000_000,
        time_us % 1_000_000,
        iface
    )?;
    let write_id = |w: &mut W, id: u32| {
        if id & EFF_FLAG != 0 {
            write!(w, "{:08X}", id & EFF_MASK)
        } else {
            write!(w, "{id:03X}")
        }
    };
    match frame {
        RxFrame::Data(f) => {
            write_id(w, f.id)?;
            w.write_str(if f.fd { "##1" } else { "#" })?;
            for b in f.payload() {
                write!(w, "{b:02X}")?;
            }
            Ok(())
        }
        RxFrame::Remote { id, len } => {
            write_id(w, *id)?;
            if *len == 0 {
                w.write_str("#R")
            } else {
                write!(w, "#R{len}")
            }
        }
        RxFrame::Error { class, data } => {
            write!(w, "{:08X}#", class | 0x2000_0000)?;
            for b in data {
                write!(w, "{b:02X}")?;
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::String;

    #[test]
    fn classic_line() {
        let r = parse_candump_line("(1436509052.249713) vcan0 044#2A366C2BBA\n").unwrap();
        assert_eq!(r.time_us, 1_436_509_052_249_713);
        assert_eq!(r.iface, "vcan0");
        let RxFrame::Data(f) = r.frame else { panic!() };
        assert_eq!((f.id, f.len, f.fd), (0x044, 5, false));
        assert_eq!(f.payload(), &[0x2A, 0x36, 0x6C, 0x2B, 0xBA]);
    }

    #[test]
    fn empty_payload_extended_remote_error_fd() {
        let r = parse_candump_line("(0.000001) can1 080#").unwrap();
        assert_eq!(r.frame, RxFrame::Data(CanFrame::new(0x80, &[]).unwrap()));
        let r = parse_candump_line("(1.5) vcan0 1ABCDEF0#01").unwrap();
        assert_eq!(r.time_us, 1_500_000);
        let RxFrame::Data(f) = r.frame else { panic!() };
        assert!(f.is_extended());
        assert_eq!(f.id & EFF_MASK, 0x1ABC_DEF0);
        let r = parse_candump_line("(2.000000) vcan0 123#R").unwrap();
        assert_eq!(r.frame, RxFrame::Remote { id: 0x123, len: 0 });
        let r = parse_candump_line("(2.000000) vcan0 20000040#0000000000000000").unwrap();
        assert!(matches!(
            r.frame,
            RxFrame::Error {
                class: ERR_CLASS_BUSOFF,
                ..
            }
        ));
        let r = parse_candump_line("(3.000000) vcan1 181##1112233445566778899AA").unwrap();
        let RxFrame::Data(f) = r.frame else { panic!() };
        assert!(f.fd);
        assert_eq!(f.len, 12); // 10 bytes padded to the FD length 12
        assert_eq!(
            f.payload()[..10],
            [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88, 0x99, 0xAA]
        );
    }

    #[test]
    fn rejects_bad_lines() {
        use CandumpErrorKind::*;
        let kind = |s| parse_candump_line(s).unwrap_err().kind;
        assert_eq!(kind("vcan0 123#00"), Timestamp);
        assert_eq!(kind("(1.x) vcan0 123#00"), Timestamp);
        assert_eq!(kind("(1.0)"), Interface);
        assert_eq!(kind("(1.0) vcan0 12#00"), Identifier);
        assert_eq!(kind("(1.0) vcan0 800#00"), Identifier);
        assert_eq!(kind("(1.0) vcan0 123"), Identifier);
        assert_eq!(kind("(1.0) vcan0 123#0"), Data);
        assert_eq!(kind("(1.0) vcan0 123#0G"), Data);
        assert_eq!(kind("(1.0) vcan0 123#001122334455667788"), TooLong);
        assert_eq!(kind("(1.0) vcan0 123#00 junk"), Trailing);
    }

    #[test]
    fn write_then_parse_round_trips() {
        let frames = [
            RxFrame::Data(CanFrame::new(0x201, &[1, 2, 3, 4]).unwrap()),
            RxFrame::Data(CanFrame::new_fd(0x181, &[9; 10]).unwrap()),
            RxFrame::Data(CanFrame::new(0x1234_5678 | EFF_FLAG, &[]).unwrap()),
            RxFrame::Remote { id: 0x701, len: 1 },
            RxFrame::Error {
                class: ERR_CLASS_BUSOFF,
                data: [0, 1, 2, 3, 4, 5, 6, 7],
            },
        ];
        for f in frames {
            let mut s = String::new();
            write_candump_line(&mut s, 12_000_345, "vcan0", &f).unwrap();
            let r = parse_candump_line(&s).unwrap();
            assert_eq!(
                (r.time_us, r.iface, r.frame),
                (12_000_345, "vcan0", f),
                "{s}"
            );
        }
    }

    #[test]
    fn frame_constructors() {
        assert!(matches!(
            CanFrame::new(1, &[0; 9]),
            Err(CanError::TooLong { len: 9, max: 8 })
        ));
        assert_eq!(CanFrame::new_fd(1, &[0; 33]).unwrap().len, 48);
        assert!(CanFrame::new_fd(1, &[0; 65]).is_err());
        let f = CanFrame::new(0x181, &[1, 2]).unwrap();
        assert_eq!(
            f.expect_len(3),
            Err(CanError::Dlc {
                id: 0x181,
                expected: 3,
                got: 2
            })
        );
        assert_eq!(fd_len_to_dlc(12), 9);
        assert_eq!(fd_len_to_dlc(64), 15);
    }
}
