//! CANopen (CiA 301) and the CiA 402 drive profile in **cyclic synchronous torque** (CST) mode:
//! pure encode/decode of NMT, SYNC, PDOs, heartbeat, EMCY and expedited SDO, the 402 state
//! machine (both the drive's side and the master's sequencer), and per-joint scaling.
//!
//! PDO layout used by toptrack (configured by SDO before the loop, see [`config_sequence`]):
//!
//! | PDO | COB-ID | classic bus | CAN FD bus |
//! |---|---|---|---|
//! | RPDO1 | 0x200+node | controlword u16, target torque i16 (‰ of rated) — 4 B | same, FD frame |
//! | TPDO1 | 0x180+node | statusword u16, position actual i32 \[counts\] — 6 B | statusword, position, velocity actual i32 — 10 B (sent as 12) |
//! | TPDO2 | 0x280+node | velocity actual i32 \[counts/s\] — 4 B | not used |
//!
//! (statusword + position + velocity is 10 bytes, more than one classic frame holds.)

use super::frames::{CanError, CanFrame, Quantity};
use serde::Deserialize;

/// COB-ID of NMT commands.
pub const COB_NMT: u32 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u32 = 0x080;
/// COB-ID base of EMCY (+ node).
pub const COB_EMCY: u32 = 0x080;
/// COB-ID base of TPDO1 (+ node).
pub const COB_TPDO1: u32 = 0x180;
/// COB-ID base of RPDO1 (+ node).
pub const COB_RPDO1: u32 = 0x200;
/// COB-ID base of TPDO2 (+ node).
pub const COB_TPDO2: u32 = 0x280;
/// COB-ID base of SDO server → client (+ node).
pub const COB_SDO_TX: u32 = 0x580;
/// COB-ID base of SDO client → server (+ node).
pub const COB_SDO_RX: u32 = 0x600;
/// COB-ID base of heartbeat / boot-up (+ node).
pub const COB_HEARTBEAT: u32 = 0x700;

/// Mode of operation 0x6060 value for cyclic synchronous torque.
pub const MODE_CST: i8 = 10;

/// Ok for a CANopen node id (1..=127).
pub fn check_node(node: u8) -> Result<u8, CanError> {
    if (1..=127).contains(&node) {
        Ok(node)
    } else {
        Err(CanError::BadNode { node })
    }
}

// ---------------------------------------------------------------------------------------------
// NMT, SYNC, heartbeat
// ---------------------------------------------------------------------------------------------

/// NMT commands (CiA 301 §7.2.8.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtCommand {
    /// Start remote node → Operational.
    Start = 0x01,
    /// Stop remote node → Stopped.
    Stop = 0x02,
    /// Enter pre-operational.
    EnterPreOperational = 0x80,
    /// Reset node (application + communication).
    ResetNode = 0x81,
    /// Reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    fn from_byte(b: u8) -> Option<Self> {
        Some(match b {
            0x01 => Self::Start,
            0x02 => Self::Stop,
            0x80 => Self::EnterPreOperational,
            0x81 => Self::ResetNode,
            0x82 => Self::ResetCommunication,
            _ => return None,
        })
    }
}

/// NMT command frame for `node` (0 = all nodes).
pub fn nmt_frame(cmd: NmtCommand, node: u8) -> CanFrame {
    CanFrame::new(COB_NMT, &[cmd as u8, node & 0x7F]).unwrap_or(CanFrame::new_empty(COB_NMT))
}

/// Decode an NMT command frame → (command, addressed node; 0 = all).
pub fn decode_nmt(f: &CanFrame) -> Result<(NmtCommand, u8), CanError> {
    if f.id != COB_NMT {
        return Err(CanError::UnexpectedId { id: f.id });
    }
    let p = f.expect_len(2)?;
    let cmd = NmtCommand::from_byte(p[0]).ok_or(CanError::BadPayload {
        id: f.id,
        byte0: p[0],
    })?;
    Ok((cmd, p[1]))
}

/// The SYNC frame (no counter, DLC 0).
pub fn sync_frame() -> CanFrame {
    CanFrame::new_empty(COB_SYNC)
}

/// NMT state as reported in heartbeat / boot-up messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtState {
    /// Boot-up message (sent once after initialisation).
    BootUp = 0x00,
    /// Stopped.
    Stopped = 0x04,
    /// Operational (PDOs active).
    Operational = 0x05,
    /// Pre-operational (SDO only).
    PreOperational = 0x7F,
}

/// Heartbeat (or boot-up) frame of `node`.
pub fn heartbeat_frame(node: u8, state: NmtState) -> CanFrame {
    CanFrame::new(COB_HEARTBEAT + u32::from(node), &[state as u8])
        .unwrap_or(CanFrame::new_empty(COB_HEARTBEAT))
}

/// Decode a heartbeat frame → (node, state).
pub fn decode_heartbeat(f: &CanFrame) -> Result<(u8, NmtState), CanError> {
    let node = node_of(f, COB_HEARTBEAT)?;
    let p = f.expect_len(1)?;
    let st = match p[0] & 0x7F {
        0x00 => NmtState::BootUp,
        0x04 => NmtState::Stopped,
        0x05 => NmtState::Operational,
        0x7F => NmtState::PreOperational,
        b => return Err(CanError::BadPayload { id: f.id, byte0: b }),
    };
    Ok((node, st))
}

fn node_of(f: &CanFrame, base: u32) -> Result<u8, CanError> {
    match f.std_id() {
        Some(id) if u32::from(id) > base && u32::from(id) <= base + 127 => {
            Ok((u32::from(id) - base) as u8)
        }
        _ => Err(CanError::UnexpectedId { id: f.id }),
    }
}

impl CanFrame {
    /// A classic frame with no payload.
    pub const fn new_empty(id: u32) -> Self {
        Self {
            id,
            data: [0; 64],
            len: 0,
            fd: false,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// CiA 402 state machine
// ---------------------------------------------------------------------------------------------

/// Controlword bit: switch on.
pub const CW_SWITCH_ON: u16 = 1 << 0;
/// Controlword bit: enable voltage.
pub const CW_ENABLE_VOLTAGE: u16 = 1 << 1;
/// Controlword bit: quick stop (active **low**).
pub const CW_QUICK_STOP: u16 = 1 << 2;
/// Controlword bit: enable operation.
pub const CW_ENABLE_OPERATION: u16 = 1 << 3;
/// Controlword bit: fault reset (rising edge).
pub const CW_FAULT_RESET: u16 = 1 << 7;

/// Statusword bit: warning.
pub const SW_WARNING: u16 = 1 << 7;
/// Statusword bit: remote (controlled over the bus).
pub const SW_REMOTE: u16 = 1 << 9;
/// Statusword bit 12 in CST: drive follows the target torque.
pub const SW_FOLLOWS_TARGET: u16 = 1 << 12;

/// The CiA 402 power state machine states (CiA 402-2 §8.1), decoded from the statusword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cia402State {
    /// Not ready to switch on (initialising).
    NotReadyToSwitchOn,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage on, no torque).
    SwitchedOn,
    /// Operation enabled (torque follows the target).
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl Cia402State {
    /// Decode the statusword (bits 0–3, 5, 6).
    pub fn from_statusword(sw: u16) -> Self {
        match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => Self::NotReadyToSwitchOn,
            (0x40, _) => Self::SwitchOnDisabled,
            (0x0F, _) => Self::FaultReactionActive,
            (0x08, _) => Self::Fault,
            (_, 0x21) => Self::ReadyToSwitchOn,
            (_, 0x23) => Self::SwitchedOn,
            (_, 0x27) => Self::OperationEnabled,
            (_, 0x07) => Self::QuickStopActive,
            // Undefined bit patterns: treat as the worst case.
            _ => Self::Fault,
        }
    }

    /// The statusword bits (0–3, 5, 6; voltage enabled bit 4 when powered) of this state.
    pub fn statusword_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0x00,
            Self::SwitchOnDisabled => 0x40,
            Self::ReadyToSwitchOn => 0x21,
            Self::SwitchedOn => 0x33,
            Self::OperationEnabled => 0x37,
            Self::QuickStopActive => 0x17,
            Self::FaultReactionActive => 0x1F,
            Self::Fault => 0x08,
        }
    }

    /// Whether the drive applies the commanded torque in this state.
    pub fn torque_enabled(self) -> bool {
        self == Self::OperationEnabled
    }

    /// Whether the state is a fault state.
    pub fn is_fault(self) -> bool {
        matches!(self, Self::Fault | Self::FaultReactionActive)
    }
}

/// Device control commands, decoded from the controlword (CiA 402-2 Table 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveCommand {
    /// Shutdown: 0xxx x110.
    Shutdown,
    /// Switch on / disable operation: 0xxx 0111.
    SwitchOn,
    /// Disable voltage: 0xxx xx0x.
    DisableVoltage,
    /// Quick stop: 0xxx x01x.
    QuickStop,
    /// Enable operation: 0xxx 1111.
    EnableOperation,
    /// Fault reset: bit 7 set (acts on its rising edge).
    FaultReset,
}

impl DriveCommand {
    /// Decode a controlword.
    pub fn from_controlword(cw: u16) -> Self {
        if cw & CW_FAULT_RESET != 0 {
            Self::FaultReset
        } else if cw & 0x02 == 0 {
            Self::DisableVoltage
        } else if cw & 0x06 == 0x02 {
            Self::QuickStop
        } else if cw & 0x07 == 0x06 {
            Self::Shutdown
        } else if cw & 0x0F == 0x07 {
            Self::SwitchOn
        } else {
            Self::EnableOperation
        }
    }

    /// The canonical controlword for this command.
    pub fn controlword(self) -> u16 {
        match self {
            Self::Shutdown => 0x0006,
            Self::SwitchOn => 0x0007,
            Self::DisableVoltage => 0x0000,
            Self::QuickStop => 0x0002,
            Self::EnableOperation => 0x000F,
            Self::FaultReset => 0x0080,
        }
    }
}

/// The drive's side of the 402 state machine: the next state after receiving controlword `cw`
/// (with the previous controlword `prev_cw`, for the fault-reset edge). Faults are entered by the
/// drive itself, not by a controlword.
pub fn drive_transition(state: Cia402State, prev_cw: u16, cw: u16) -> Cia402State {
    use Cia402State as S;
    use DriveCommand as C;
    let cmd = DriveCommand::from_controlword(cw);
    let reset_edge = cw & CW_FAULT_RESET != 0 && prev_cw & CW_FAULT_RESET == 0;
    match (state, cmd) {
        (S::Fault, C::FaultReset) if reset_edge => S::SwitchOnDisabled,
        (S::Fault | S::FaultReactionActive | S::NotReadyToSwitchOn, _) => state,
        (_, C::FaultReset) => state,
        (S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled,
        (S::QuickStopActive, _) => S::QuickStopActive,
        (S::OperationEnabled, C::QuickStop) => S::QuickStopActive,
        (_, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled,
        (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn,
        (S::SwitchOnDisabled, _) => S::SwitchOnDisabled,
        (_, C::Shutdown) => S::ReadyToSwitchOn,
        (S::ReadyToSwitchOn | S::OperationEnabled, C::SwitchOn) => S::SwitchedOn,
        (S::SwitchedOn, C::SwitchOn) => S::SwitchedOn,
        (S::ReadyToSwitchOn | S::SwitchedOn | S::OperationEnabled, C::EnableOperation) => {
            S::OperationEnabled
        }
    }
}

/// The master's sequencer: the controlword to send next to bring a drive in `state` towards
/// Operation enabled (fault → fault reset → switch on disabled → … → operation enabled).
/// `prev_cw` is the controlword sent last (fault reset needs a rising edge).
pub fn controlword_towards_enabled(state: Cia402State, prev_cw: u16) -> u16 {
    use Cia402State as S;
    match state {
        S::NotReadyToSwitchOn | S::FaultReactionActive | S::QuickStopActive => 0x0000,
        S::Fault => {
            if prev_cw & CW_FAULT_RESET != 0 {
                0x0000
            } else {
                DriveCommand::FaultReset.controlword()
            }
        }
        S::SwitchOnDisabled => DriveCommand::Shutdown.controlword(),
        S::ReadyToSwitchOn => DriveCommand::SwitchOn.controlword(),
        S::SwitchedOn | S::OperationEnabled => DriveCommand::EnableOperation.controlword(),
    }
}

// ---------------------------------------------------------------------------------------------
// PDOs
// ---------------------------------------------------------------------------------------------

/// RPDO1 contents: controlword and target torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rpdo1 {
    /// 0x6040 controlword.
    pub controlword: u16,
    /// 0x6071 target torque, per mille of rated torque (0x6076).
    pub target_torque_permille: i16,
}

/// Encode RPDO1 for `node` (4 bytes; FD frame on an FD bus).
pub fn encode_rpdo1(node: u8, r: &Rpdo1, fd: bool) -> Result<CanFrame, CanError> {
    check_node(node)?;
    let mut p = [0u8; 4];
    p[..2].copy_from_slice(&r.controlword.to_le_bytes());
    p[2..].copy_from_slice(&r.target_torque_permille.to_le_bytes());
    CanFrame::with_fd(COB_RPDO1 + u32::from(node), &p, fd)
}

/// Decode RPDO1 (drive side). DLC must be 4.
pub fn decode_rpdo1(f: &CanFrame) -> Result<(u8, Rpdo1), CanError> {
    let node = node_of(f, COB_RPDO1)?;
    let p = f.expect_len(4)?;
    Ok((
        node,
        Rpdo1 {
            controlword: u16::from_le_bytes([p[0], p[1]]),
            target_torque_permille: i16::from_le_bytes([p[2], p[3]]),
        },
    ))
}

/// Raw drive feedback, in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveFeedback {
    /// 0x6041 statusword.
    pub statusword: u16,
    /// 0x6064 position actual value \[encoder counts\].
    pub position_counts: i32,
    /// 0x606C velocity actual value \[counts/s\].
    pub velocity_counts_s: i32,
}

/// A decoded transmit PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tpdo {
    /// Classic TPDO1: statusword and position.
    StatusPosition {
        /// statusword
        statusword: u16,
        /// position actual \[counts\]
        position_counts: i32,
    },
    /// Classic TPDO2: velocity.
    Velocity {
        /// velocity actual \[counts/s\]
        velocity_counts_s: i32,
    },
    /// FD TPDO1: all three.
    Full(DriveFeedback),
}

/// Encode the TPDO(s) of one SYNC cycle (drive side): two classic frames, or one FD frame.
/// Returns the frames and how many of them are used.
pub fn encode_tpdos(
    node: u8,
    fb: &DriveFeedback,
    fd: bool,
) -> Result<([CanFrame; 2], usize), CanError> {
    check_node(node)?;
    let n = u32::from(node);
    let sw = fb.statusword.to_le_bytes();
    let pos = fb.position_counts.to_le_bytes();
    let vel = fb.velocity_counts_s.to_le_bytes();
    if fd {
        let mut p = [0u8; 10];
        p[..2].copy_from_slice(&sw);
        p[2..6].copy_from_slice(&pos);
        p[6..].copy_from_slice(&vel);
        let f = CanFrame::new_fd(COB_TPDO1 + n, &p)?;
        Ok(([f, f], 1))
    } else {
        let mut p = [0u8; 6];
        p[..2].copy_from_slice(&sw);
        p[2..].copy_from_slice(&pos);
        Ok((
            [
                CanFrame::new(COB_TPDO1 + n, &p)?,
                CanFrame::new(COB_TPDO2 + n, &vel)?,
            ],
            2,
        ))
    }
}

/// Decode a TPDO (master side). Classic TPDO1 must be 6 bytes, TPDO2 4 bytes, FD TPDO1 10 or 12.
pub fn decode_tpdo(f: &CanFrame) -> Result<(u8, Tpdo), CanError> {
    let le32 = |p: &[u8]| i32::from_le_bytes([p[0], p[1], p[2], p[3]]);
    if let Ok(node) = node_of(f, COB_TPDO1) {
        if f.fd && (f.len == 10 || f.len == 12) {
            let p = f.payload();
            return Ok((
                node,
                Tpdo::Full(DriveFeedback {
                    statusword: u16::from_le_bytes([p[0], p[1]]),
                    position_counts: le32(&p[2..]),
                    velocity_counts_s: le32(&p[6..]),
                }),
            ));
        }
        let p = f.expect_len(if f.fd { 12 } else { 6 })?;
        return Ok((
            node,
            Tpdo::StatusPosition {
                statusword: u16::from_le_bytes([p[0], p[1]]),
                position_counts: le32(&p[2..]),
            },
        ));
    }
    let node = node_of(f, COB_TPDO2)?;
    let p = f.expect_len(4)?;
    Ok((
        node,
        Tpdo::Velocity {
            velocity_counts_s: le32(p),
        },
    ))
}

// ---------------------------------------------------------------------------------------------
// EMCY
// ---------------------------------------------------------------------------------------------

/// An emergency message (CiA 301 §7.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Emergency {
    /// Emergency error code (CiA 301 Table 21, CiA 402 additions).
    pub code: u16,
    /// Error register 0x1001.
    pub register: u8,
    /// Manufacturer-specific bytes.
    pub manufacturer: [u8; 5],
}

/// The class of a drive fault, from the EMCY error code's high byte(s).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveFault {
    /// 0x00xx: error reset / no error (the drive cleared its errors).
    ErrorReset,
    /// 0x10xx generic error.
    Generic,
    /// 0x2xxx current (e.g. 0x2310 continuous over-current).
    Current,
    /// 0x3xxx voltage (0x3210 DC-link over-voltage, 0x3220 under-voltage).
    Voltage,
    /// 0x4xxx temperature.
    Temperature,
    /// 0x5xxx device hardware.
    Hardware,
    /// 0x6xxx device software.
    Software,
    /// 0x7xxx additional modules (0x7305 incremental encoder, …).
    AdditionalModule,
    /// 0x81xx communication (CAN overrun, error passive, heartbeat/life guard, bus-off recovery).
    Communication,
    /// 0x82xx protocol (0x8210 PDO length, 0x8250 RPDO timeout).
    Protocol,
    /// 0x86xx/0x87xx position control (0x8611 following error).
    Control,
    /// Other 0x8xxx monitoring.
    Monitoring,
    /// 0x9xxx external error.
    External,
    /// 0xFFxx device specific.
    DeviceSpecific,
    /// Anything else.
    Other,
}

impl Emergency {
    /// The typed fault class.
    pub fn fault(&self) -> DriveFault {
        use DriveFault as F;
        match self.code >> 8 {
            0x00 => F::ErrorReset,
            0x10 => F::Generic,
            0x20..=0x2F => F::Current,
            0x30..=0x3F => F::Voltage,
            0x40..=0x4F => F::Temperature,
            0x50..=0x5F => F::Hardware,
            0x60..=0x6F => F::Software,
            0x70..=0x7F => F::AdditionalModule,
            0x81 => F::Communication,
            0x82 => F::Protocol,
            0x86 | 0x87 => F::Control,
            0x80..=0x8F => F::Monitoring,
            0x90..=0x9F => F::External,
            0xFF => F::DeviceSpecific,
            _ => F::Other,
        }
    }

    /// Whether this EMCY reports an active fault (not an "error reset").
    pub fn is_fault(&self) -> bool {
        self.fault() != DriveFault::ErrorReset
    }
}

/// Encode an EMCY frame (drive side).
pub fn encode_emcy(node: u8, e: &Emergency) -> Result<CanFrame, CanError> {
    check_node(node)?;
    let mut p = [0u8; 8];
    p[..2].copy_from_slice(&e.code.to_le_bytes());
    p[2] = e.register;
    p[3..].copy_from_slice(&e.manufacturer);
    CanFrame::new(COB_EMCY + u32::from(node), &p)
}

/// Decode an EMCY frame (id 0x81..=0xFF, DLC 8).
pub fn decode_emcy(f: &CanFrame) -> Result<(u8, Emergency), CanError> {
    let node = node_of(f, COB_EMCY)?;
    let p = f.expect_len(8)?;
    let mut manufacturer = [0u8; 5];
    manufacturer.copy_from_slice(&p[3..8]);
    Ok((
        node,
        Emergency {
            code: u16::from_le_bytes([p[0], p[1]]),
            register: p[2],
            manufacturer,
        },
    ))
}

// ---------------------------------------------------------------------------------------------
// SDO (expedited only)
// ---------------------------------------------------------------------------------------------

/// SDO abort codes (CiA 301 Table 22).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoAbort {
    /// 0x0503_0000 toggle bit not alternated.
    Toggle,
    /// 0x0504_0000 SDO protocol timed out.
    Timeout,
    /// 0x0504_0001 command specifier not valid or unknown.
    CommandSpecifier,
    /// 0x0601_0000 unsupported access to an object.
    UnsupportedAccess,
    /// 0x0601_0001 attempt to read a write-only object.
    WriteOnly,
    /// 0x0601_0002 attempt to write a read-only object.
    ReadOnly,
    /// 0x0602_0000 object does not exist in the object dictionary.
    NoObject,
    /// 0x0604_0041 object cannot be mapped to the PDO.
    NotMappable,
    /// 0x0604_0042 number and length of mapped objects would exceed PDO length.
    PdoLength,
    /// 0x0606_0000 access failed due to a hardware error.
    Hardware,
    /// 0x0607_0010 data type does not match, length of service parameter does not match.
    LengthMismatch,
    /// 0x0609_0011 sub-index does not exist.
    NoSubindex,
    /// 0x0609_0030 invalid value for parameter.
    InvalidValue,
    /// 0x0609_0031 value of parameter written too high.
    ValueTooHigh,
    /// 0x0609_0032 value of parameter written too low.
    ValueTooLow,
    /// 0x0800_0000 general error.
    General,
    /// 0x0800_0022 data cannot be transferred because of the present device state.
    DeviceState,
    /// Any other code.
    Other(u32),
}

impl SdoAbort {
    /// From the 32-bit abort code.
    pub fn from_code(c: u32) -> Self {
        match c {
            0x0503_0000 => Self::Toggle,
            0x0504_0000 => Self::Timeout,
            0x0504_0001 => Self::CommandSpecifier,
            0x0601_0000 => Self::UnsupportedAccess,
            0x0601_0001 => Self::WriteOnly,
            0x0601_0002 => Self::ReadOnly,
            0x0602_0000 => Self::NoObject,
            0x0604_0041 => Self::NotMappable,
            0x0604_0042 => Self::PdoLength,
            0x0606_0000 => Self::Hardware,
            0x0607_0010 => Self::LengthMismatch,
            0x0609_0011 => Self::NoSubindex,
            0x0609_0030 => Self::InvalidValue,
            0x0609_0031 => Self::ValueTooHigh,
            0x0609_0032 => Self::ValueTooLow,
            0x0800_0000 => Self::General,
            0x0800_0022 => Self::DeviceState,
            c => Self::Other(c),
        }
    }

    /// The 32-bit abort code.
    pub fn code(self) -> u32 {
        match self {
            Self::Toggle => 0x0503_0000,
            Self::Timeout => 0x0504_0000,
            Self::CommandSpecifier => 0x0504_0001,
            Self::UnsupportedAccess => 0x0601_0000,
            Self::WriteOnly => 0x0601_0001,
            Self::ReadOnly => 0x0601_0002,
            Self::NoObject => 0x0602_0000,
            Self::NotMappable => 0x0604_0041,
            Self::PdoLength => 0x0604_0042,
            Self::Hardware => 0x0606_0000,
            Self::LengthMismatch => 0x0607_0010,
            Self::NoSubindex => 0x0609_0011,
            Self::InvalidValue => 0x0609_0030,
            Self::ValueTooHigh => 0x0609_0031,
            Self::ValueTooLow => 0x0609_0032,
            Self::General => 0x0800_0000,
            Self::DeviceState => 0x0800_0022,
            Self::Other(c) => c,
        }
    }
}

/// An object dictionary address.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct OdIndex {
    /// index
    pub index: u16,
    /// sub-index
    pub sub: u8,
}

/// Shorthand for an [`OdIndex`].
pub const fn od(index: u16, sub: u8) -> OdIndex {
    OdIndex { index, sub }
}

/// SDO requests (client → server).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoRequest {
    /// Expedited download (write) of `size` (1..=4) bytes of `value` (little-endian).
    Download {
        /// where
        at: OdIndex,
        /// the value, zero-extended
        value: u32,
        /// bytes 1..=4
        size: u8,
    },
    /// Upload (read) request.
    Upload {
        /// where
        at: OdIndex,
    },
}

/// SDO responses (server → client).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoResponse {
    /// Download acknowledged.
    DownloadAck {
        /// where
        at: OdIndex,
    },
    /// Expedited upload response.
    Upload {
        /// where
        at: OdIndex,
        /// the value, zero-extended
        value: u32,
        /// bytes 1..=4 (4 when the server did not indicate a size)
        size: u8,
    },
    /// Abort.
    Abort {
        /// where
        at: OdIndex,
        /// why
        abort: SdoAbort,
    },
}

fn sdo_bytes(cs: u8, at: OdIndex, value: u32) -> [u8; 8] {
    let mut p = [0u8; 8];
    p[0] = cs;
    p[1..3].copy_from_slice(&at.index.to_le_bytes());
    p[3] = at.sub;
    p[4..].copy_from_slice(&value.to_le_bytes());
    p
}

fn sdo_at(p: &[u8]) -> OdIndex {
    od(u16::from_le_bytes([p[1], p[2]]), p[3])
}

fn size_mask(size: u8) -> u32 {
    if size >= 4 {
        u32::MAX
    } else {
        (1u32 << (8 * u32::from(size))) - 1
    }
}

/// Encode an SDO request to `node` (client side).
pub fn encode_sdo_request(node: u8, r: &SdoRequest) -> Result<CanFrame, CanError> {
    check_node(node)?;
    let p = match *r {
        SdoRequest::Download { at, value, size } => {
            if !(1..=4).contains(&size) {
                return Err(CanError::TooLong { len: size, max: 4 });
            }
            // ccs=1, n = 4 - size, e=1, s=1
            let cs = 0x20 | ((4 - size) << 2) | 0x03;
            sdo_bytes(cs, at, value & size_mask(size))
        }
        SdoRequest::Upload { at } => sdo_bytes(0x40, at, 0),
    };
    CanFrame::new(COB_SDO_RX + u32::from(node), &p)
}

/// Decode an SDO request (server side). Only expedited transfers are supported; segmented
/// requests are reported as [`CanError::BadPayload`] (the drive answers with an abort).
pub fn decode_sdo_request(f: &CanFrame) -> Result<(u8, SdoRequest), CanError> {
    let node = node_of(f, COB_SDO_RX)?;
    let p = f.expect_len(8)?;
    let at = sdo_at(p);
    let value = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
    match p[0] >> 5 {
        1 if p[0] & 0x02 != 0 => {
            let size = if p[0] & 0x01 != 0 {
                4 - ((p[0] >> 2) & 0x03)
            } else {
                4
            };
            Ok((
                node,
                SdoRequest::Download {
                    at,
                    value: value & size_mask(size),
                    size,
                },
            ))
        }
        2 => Ok((node, SdoRequest::Upload { at })),
        _ => Err(CanError::BadPayload {
            id: f.id,
            byte0: p[0],
        }),
    }
}

/// Encode an SDO response from `node` (server side).
pub fn encode_sdo_response(node: u8, r: &SdoResponse) -> Result<CanFrame, CanError> {
    check_node(node)?;
    let p = match *r {
        SdoResponse::DownloadAck { at } => sdo_bytes(0x60, at, 0),
        SdoResponse::Upload { at, value, size } => {
            let size = size.clamp(1, 4);
            sdo_bytes(0x40 | ((4 - size) << 2) | 0x03, at, value & size_mask(size))
        }
        SdoResponse::Abort { at, abort } => sdo_bytes(0x80, at, abort.code()),
    };
    CanFrame::new(COB_SDO_TX + u32::from(node), &p)
}

/// Decode an SDO response (client side).
pub fn decode_sdo_response(f: &CanFrame) -> Result<(u8, SdoResponse), CanError> {
    let node = node_of(f, COB_SDO_TX)?;
    let p = f.expect_len(8)?;
    let at = sdo_at(p);
    let value = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
    match p[0] >> 5 {
        3 => Ok((node, SdoResponse::DownloadAck { at })),
        2 if p[0] & 0x02 != 0 => {
            let size = if p[0] & 0x01 != 0 {
                4 - ((p[0] >> 2) & 0x03)
            } else {
                4
            };
            Ok((
                node,
                SdoResponse::Upload {
                    at,
                    value: value & size_mask(size),
                    size,
                },
            ))
        }
        4 => Ok((
            node,
            SdoResponse::Abort {
                at,
                abort: SdoAbort::from_code(value),
            },
        )),
        _ => Err(CanError::BadPayload {
            id: f.id,
            byte0: p[0],
        }),
    }
}

/// One configuration write: `value` of `size` bytes at `at`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SdoWrite {
    /// where
    pub at: OdIndex,
    /// the value
    pub value: u32,
    /// bytes 1..=4
    pub size: u8,
}

const fn w(index: u16, sub: u8, value: u32, size: u8) -> SdoWrite {
    SdoWrite {
        at: od(index, sub),
        value,
        size,
    }
}

/// What to configure on a CST drive before the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSetup {
    /// Node id.
    pub node: u8,
    /// Rated torque 0x6076 \[N·m\] (written in mN·m).
    pub rated_torque_nm: f64,
    /// Heartbeat producer time 0x1017 \[ms\].
    pub heartbeat_ms: u16,
    /// Communication cycle period 0x1006 \[µs\].
    pub cycle_us: u32,
    /// Synchronous window length 0x1007 \[µs\].
    pub sync_window_us: u32,
    /// FD bus: TPDO1 carries statusword, position and velocity; else TPDO2 carries velocity.
    pub fd: bool,
}

/// Object indices used in the configuration.
pub mod obj {
    use super::{OdIndex, od};
    /// 0x6040 controlword.
    pub const CONTROLWORD: OdIndex = od(0x6040, 0);
    /// 0x6041 statusword.
    pub const STATUSWORD: OdIndex = od(0x6041, 0);
    /// 0x6060 modes of operation.
    pub const MODE: OdIndex = od(0x6060, 0);
    /// 0x6061 modes of operation display.
    pub const MODE_DISPLAY: OdIndex = od(0x6061, 0);
    /// 0x6076 rated torque \[mN·m\].
    pub const RATED_TORQUE: OdIndex = od(0x6076, 0);
    /// 0x1017 producer heartbeat time \[ms\].
    pub const HEARTBEAT: OdIndex = od(0x1017, 0);
    /// 0x1006 communication cycle period \[µs\].
    pub const CYCLE: OdIndex = od(0x1006, 0);
    /// 0x1007 synchronous window length \[µs\].
    pub const SYNC_WINDOW: OdIndex = od(0x1007, 0);
}

/// The SDO writes that configure a drive for CST with toptrack's PDO layout (module doc), in
/// order: PDOs disabled, mapped, re-enabled; mode 10; rated torque; heartbeat; cycle; sync window.
pub fn config_sequence(s: &DriveSetup) -> Result<Vec<SdoWrite>, CanError> {
    check_node(s.node)?;
    if !(s.rated_torque_nm.is_finite() && s.rated_torque_nm > 0.0) {
        return Err(CanError::NotFinite {
            what: Quantity::Torque,
        });
    }
    let n = u32::from(s.node);
    let off = 0x8000_0000u32; // COB-ID "PDO not valid"
    let mut v = vec![
        // RPDO1: controlword + target torque, synchronous
        w(0x1400, 1, off | (COB_RPDO1 + n), 4),
        w(0x1400, 2, 1, 1),
        w(0x1600, 0, 0, 1),
        w(0x1600, 1, 0x6040_0010, 4),
        w(0x1600, 2, 0x6071_0010, 4),
        w(0x1600, 0, 2, 1),
        w(0x1400, 1, COB_RPDO1 + n, 4),
        // TPDO1: statusword + position (+ velocity on FD), on every SYNC
        w(0x1800, 1, off | (COB_TPDO1 + n), 4),
        w(0x1800, 2, 1, 1),
        w(0x1A00, 0, 0, 1),
        w(0x1A00, 1, 0x6041_0010, 4),
        w(0x1A00, 2, 0x6064_0020, 4),
    ];
    if s.fd {
        v.extend([w(0x1A00, 3, 0x606C_0020, 4), w(0x1A00, 0, 3, 1)]);
        v.push(w(0x1800, 1, COB_TPDO1 + n, 4));
        v.push(w(0x1801, 1, off | (COB_TPDO2 + n), 4));
    } else {
        v.extend([w(0x1A00, 0, 2, 1), w(0x1800, 1, COB_TPDO1 + n, 4)]);
        // TPDO2: velocity, on every SYNC
        v.extend([
            w(0x1801, 1, off | (COB_TPDO2 + n), 4),
            w(0x1801, 2, 1, 1),
            w(0x1A01, 0, 0, 1),
            w(0x1A01, 1, 0x606C_0020, 4),
            w(0x1A01, 0, 1, 1),
            w(0x1801, 1, COB_TPDO2 + n, 4),
        ]);
    }
    let rated_mnm = (s.rated_torque_nm * 1000.0)
        .round()
        .clamp(1.0, f64::from(u32::MAX)) as u32;
    v.extend([
        w(obj::MODE.index, 0, MODE_CST as u8 as u32, 1),
        w(obj::RATED_TORQUE.index, 0, rated_mnm, 4),
        w(obj::HEARTBEAT.index, 0, u32::from(s.heartbeat_ms), 2),
        w(obj::CYCLE.index, 0, s.cycle_us, 4),
        w(obj::SYNC_WINDOW.index, 0, s.sync_window_us, 4),
    ]);
    Ok(v)
}

/// Why SDO configuration failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoError {
    /// The drive aborted the transfer.
    Aborted {
        /// node
        node: u8,
        /// object
        at: OdIndex,
        /// abort code
        abort: SdoAbort,
    },
    /// The response referred to another object.
    Mismatch {
        /// node
        node: u8,
        /// expected object
        expected: OdIndex,
        /// object in the response
        got: OdIndex,
    },
    /// No answer within the timeout.
    Timeout {
        /// node
        node: u8,
        /// object
        at: OdIndex,
    },
}

impl core::fmt::Display for SdoError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Aborted { node, at, abort } => write!(
                f,
                "node {node}: SDO 0x{:04X}:{} aborted: {abort:?} (0x{:08X})",
                at.index,
                at.sub,
                abort.code()
            ),
            Self::Mismatch {
                node,
                expected,
                got,
            } => write!(
                f,
                "node {node}: SDO answer for 0x{:04X}:{} while waiting for 0x{:04X}:{}",
                got.index, got.sub, expected.index, expected.sub
            ),
            Self::Timeout { node, at } => {
                write!(
                    f,
                    "node {node}: SDO 0x{:04X}:{} timed out",
                    at.index, at.sub
                )
            }
        }
    }
}

impl core::error::Error for SdoError {}

/// Steps through a list of [`SdoWrite`]s for one node, one outstanding request at a time.
#[derive(Debug, Clone)]
pub struct SdoSequencer {
    node: u8,
    writes: Vec<SdoWrite>,
    next: usize,
    outstanding: bool,
}

/// Progress of an [`SdoSequencer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoProgress {
    /// Waiting for the answer to the current request.
    Waiting,
    /// Send this frame next.
    Send(CanFrame),
    /// All writes acknowledged.
    Done,
}

impl SdoSequencer {
    /// A sequencer for `writes` to `node`.
    pub fn new(node: u8, writes: Vec<SdoWrite>) -> Self {
        Self {
            node,
            writes,
            next: 0,
            outstanding: false,
        }
    }

    /// The next thing to do.
    pub fn poll(&mut self) -> Result<SdoProgress, CanError> {
        if self.outstanding {
            return Ok(SdoProgress::Waiting);
        }
        match self.writes.get(self.next) {
            None => Ok(SdoProgress::Done),
            Some(wr) => {
                self.outstanding = true;
                let req = SdoRequest::Download {
                    at: wr.at,
                    value: wr.value,
                    size: wr.size,
                };
                encode_sdo_request(self.node, &req).map(SdoProgress::Send)
            }
        }
    }

    /// The object currently waited for.
    pub fn current(&self) -> Option<OdIndex> {
        self.writes.get(self.next).map(|w| w.at)
    }

    /// Feed a received frame; frames of other nodes or protocols are ignored (`Ok(false)`).
    pub fn on_frame(&mut self, f: &CanFrame) -> Result<bool, SdoError> {
        let Ok((node, resp)) = decode_sdo_response(f) else {
            return Ok(false);
        };
        if node != self.node || !self.outstanding {
            return Ok(false);
        }
        let Some(expected) = self.current() else {
            return Ok(false);
        };
        match resp {
            SdoResponse::DownloadAck { at } if at == expected => {
                self.outstanding = false;
                self.next += 1;
                Ok(true)
            }
            SdoResponse::Abort { at, abort } => Err(SdoError::Aborted { node, at, abort }),
            SdoResponse::DownloadAck { at } | SdoResponse::Upload { at, .. } => {
                Err(SdoError::Mismatch {
                    node,
                    expected,
                    got: at,
                })
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Scaling
// ---------------------------------------------------------------------------------------------

/// Per-joint scaling between drive units and SI: `q = direction · counts / counts_per_rad +
/// offset_rad`, `τ_drive = direction · τ`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scaling {
    /// Encoder counts per radian of joint motion (gear ratio included) \[counts/rad\].
    pub counts_per_rad: f64,
    /// Rated torque 0x6076 at the joint \[N·m\]; target torque is in ‰ of it.
    #[serde(default = "one")]
    pub rated_torque_nm: f64,
    /// +1 or −1.
    #[serde(default = "plus_one")]
    pub direction: i8,
    /// Joint position at encoder zero \[rad\].
    #[serde(default)]
    pub offset_rad: f64,
}

fn one() -> f64 {
    1.0
}
fn plus_one() -> i8 {
    1
}

impl Scaling {
    /// Check the scaling (positive finite factors, direction ±1, finite offset); returns a
    /// description of the first bad field.
    pub fn validate(&self) -> Result<(), &'static str> {
        if !(self.counts_per_rad.is_finite() && self.counts_per_rad > 0.0) {
            return Err("counts_per_rad must be positive and finite");
        }
        if !(self.rated_torque_nm.is_finite() && self.rated_torque_nm > 0.0) {
            return Err("rated_torque_nm must be positive and finite");
        }
        if self.direction != 1 && self.direction != -1 {
            return Err("direction must be 1 or -1");
        }
        if !self.offset_rad.is_finite() {
            return Err("offset_rad must be finite");
        }
        Ok(())
    }

    fn dir(&self) -> f64 {
        f64::from(self.direction.signum())
    }

    /// Joint position \[rad\] from encoder counts.
    pub fn position_rad(&self, counts: i32) -> f64 {
        self.dir() * f64::from(counts) / self.counts_per_rad + self.offset_rad
    }

    /// Joint velocity \[rad/s\] from counts/s.
    pub fn velocity_rad_s(&self, counts_s: i32) -> f64 {
        self.dir() * f64::from(counts_s) / self.counts_per_rad
    }

    /// Encoder counts for a joint position (drive side; saturates at the i32 range).
    pub fn counts_from_rad(&self, q_rad: f64) -> Result<i32, CanError> {
        finite(q_rad, Quantity::Position)?;
        Ok(sat_i32(
            self.dir() * (q_rad - self.offset_rad) * self.counts_per_rad,
        ))
    }

    /// counts/s for a joint velocity (drive side; saturating).
    pub fn counts_s_from_rad_s(&self, qd: f64) -> Result<i32, CanError> {
        finite(qd, Quantity::Velocity)?;
        Ok(sat_i32(self.dir() * qd * self.counts_per_rad))
    }

    /// Target torque in ‰ of rated for a joint torque \[N·m\]; non-finite is refused, out of
    /// range saturates at ±32767 ‰ (never wraps).
    pub fn torque_permille(&self, tau_nm: f64) -> Result<i16, CanError> {
        finite(tau_nm, Quantity::Torque)?;
        let t = (self.dir() * tau_nm / self.rated_torque_nm * 1000.0).round();
        Ok(t.clamp(-32767.0, 32767.0) as i16)
    }

    /// Joint torque \[N·m\] for a target torque in ‰ (drive side).
    pub fn torque_nm(&self, permille: i16) -> f64 {
        self.dir() * f64::from(permille) * self.rated_torque_nm / 1000.0
    }
}

fn finite(x: f64, what: Quantity) -> Result<f64, CanError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(CanError::NotFinite { what })
    }
}

fn sat_i32(x: f64) -> i32 {
    x.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn nmt_sync_heartbeat() {
        let f = nmt_frame(NmtCommand::Start, 3);
        assert_eq!((f.id, f.payload()), (0, &[1u8, 3][..]));
        assert_eq!(decode_nmt(&f), Ok((NmtCommand::Start, 3)));
        assert_eq!(
            decode_nmt(&nmt_frame(NmtCommand::ResetNode, 0)),
            Ok((NmtCommand::ResetNode, 0))
        );
        let s = sync_frame();
        assert_eq!((s.id, s.len), (0x80, 0));
        let h = heartbeat_frame(5, NmtState::Operational);
        assert_eq!((h.id, h.payload()), (0x705, &[5u8][..]));
        assert_eq!(decode_heartbeat(&h), Ok((5, NmtState::Operational)));
        let bad = CanFrame::new(0x705, &[5, 0]).unwrap();
        assert!(matches!(decode_heartbeat(&bad), Err(CanError::Dlc { .. })));
    }

    #[test]
    fn statusword_decoding_table() {
        use Cia402State as S;
        for (sw, st) in [
            (0x0000, S::NotReadyToSwitchOn),
            (0x0250, S::SwitchOnDisabled),
            (0x0231, S::ReadyToSwitchOn),
            (0x0233, S::SwitchedOn),
            (0x1237, S::OperationEnabled),
            (0x0217, S::QuickStopActive),
            (0x021F, S::FaultReactionActive),
            (0x0218, S::Fault),
        ] {
            assert_eq!(S::from_statusword(sw), st, "{sw:#06x}");
            assert_eq!(S::from_statusword(st.statusword_bits()), st);
        }
    }

    #[test]
    fn master_sequencer_reaches_operation_enabled_from_fault() {
        let mut st = Cia402State::Fault;
        let mut cw = 0u16;
        for _ in 0..10 {
            let next = controlword_towards_enabled(st, cw);
            st = drive_transition(st, cw, next);
            cw = next;
        }
        assert_eq!(st, Cia402State::OperationEnabled);
    }

    #[test]
    fn drive_transitions() {
        use Cia402State as S;
        // (state, previous controlword, controlword) → next state
        for (from, prev, cw, to) in [
            (S::SwitchOnDisabled, 0, 0x06, S::ReadyToSwitchOn),
            (S::ReadyToSwitchOn, 0x06, 0x07, S::SwitchedOn),
            (S::SwitchedOn, 0x07, 0x0F, S::OperationEnabled),
            (S::OperationEnabled, 0x0F, 0x02, S::QuickStopActive),
            (S::QuickStopActive, 0x02, 0x0F, S::QuickStopActive),
            (S::QuickStopActive, 0x02, 0x00, S::SwitchOnDisabled),
            (S::OperationEnabled, 0x0F, 0x07, S::SwitchedOn),
            (S::OperationEnabled, 0x0F, 0x06, S::ReadyToSwitchOn),
            // no edge, no reset
            (S::Fault, 0x80, 0x80, S::Fault),
            (S::Fault, 0x00, 0x80, S::SwitchOnDisabled),
            // enable operation is refused from switch on disabled
            (S::SwitchOnDisabled, 0, 0x0F, S::SwitchOnDisabled),
        ] {
            assert_eq!(
                drive_transition(from, prev, cw),
                to,
                "{from:?} with controlword {prev:#04x} -> {cw:#04x}"
            );
        }
    }

    #[test]
    fn pdo_layouts() {
        let r = Rpdo1 {
            controlword: 0x000F,
            target_torque_permille: -1234,
        };
        let f = encode_rpdo1(2, &r, false).unwrap();
        assert_eq!((f.id, f.len), (0x202, 4));
        assert_eq!(decode_rpdo1(&f), Ok((2, r)));
        let fb = DriveFeedback {
            statusword: 0x1237,
            position_counts: -5,
            velocity_counts_s: 77,
        };
        let (fr, n) = encode_tpdos(2, &fb, false).unwrap();
        assert_eq!(n, 2);
        assert_eq!(
            (fr[0].id, fr[0].len, fr[1].id, fr[1].len),
            (0x182, 6, 0x282, 4)
        );
        assert_eq!(
            decode_tpdo(&fr[0]),
            Ok((
                2,
                Tpdo::StatusPosition {
                    statusword: 0x1237,
                    position_counts: -5
                }
            ))
        );
        assert_eq!(
            decode_tpdo(&fr[1]),
            Ok((
                2,
                Tpdo::Velocity {
                    velocity_counts_s: 77
                }
            ))
        );
        let (fr, n) = encode_tpdos(2, &fb, true).unwrap();
        assert_eq!((n, fr[0].len, fr[0].fd), (1, 12, true));
        assert_eq!(decode_tpdo(&fr[0]), Ok((2, Tpdo::Full(fb))));
        let short = CanFrame::new(0x182, &[0; 5]).unwrap();
        assert!(matches!(
            decode_tpdo(&short),
            Err(CanError::Dlc {
                expected: 6,
                got: 5,
                ..
            })
        ));
    }

    #[test]
    fn emcy() {
        let e = Emergency {
            code: 0x2310,
            register: 0x03,
            manufacturer: [1, 2, 3, 4, 5],
        };
        let f = encode_emcy(7, &e).unwrap();
        assert_eq!(f.id, 0x87);
        let (n, d) = decode_emcy(&f).unwrap();
        assert_eq!((n, d), (7, e));
        assert_eq!(d.fault(), DriveFault::Current);
        assert!(d.is_fault());
        let reset = Emergency {
            code: 0,
            register: 0,
            manufacturer: [0; 5],
        };
        assert!(!reset.is_fault());
        assert_eq!(
            Emergency {
                code: 0x8250,
                ..reset
            }
            .fault(),
            DriveFault::Protocol
        );
        assert_eq!(
            Emergency {
                code: 0x8611,
                ..reset
            }
            .fault(),
            DriveFault::Control
        );
        // SYNC (0x080) is not an EMCY
        assert!(decode_emcy(&sync_frame()).is_err());
    }

    #[test]
    fn sdo_round_trips_and_aborts() {
        let req = SdoRequest::Download {
            at: obj::MODE,
            value: 10,
            size: 1,
        };
        let f = encode_sdo_request(4, &req).unwrap();
        assert_eq!(f.id, 0x604);
        assert_eq!(f.payload(), &[0x2F, 0x60, 0x60, 0x00, 10, 0, 0, 0]);
        assert_eq!(decode_sdo_request(&f), Ok((4, req)));
        let up = SdoRequest::Upload {
            at: obj::STATUSWORD,
        };
        assert_eq!(
            decode_sdo_request(&encode_sdo_request(4, &up).unwrap()),
            Ok((4, up))
        );
        for resp in [
            SdoResponse::DownloadAck { at: obj::MODE },
            SdoResponse::Upload {
                at: obj::STATUSWORD,
                value: 0x0250,
                size: 2,
            },
            SdoResponse::Abort {
                at: obj::MODE,
                abort: SdoAbort::InvalidValue,
            },
            SdoResponse::Abort {
                at: obj::MODE,
                abort: SdoAbort::Other(0x1234_5678),
            },
        ] {
            let f = encode_sdo_response(4, &resp).unwrap();
            assert_eq!(f.id, 0x584);
            assert_eq!(decode_sdo_response(&f), Ok((4, resp)));
        }
        let f = encode_sdo_response(
            4,
            &SdoResponse::Upload {
                at: obj::MODE,
                value: 10,
                size: 1,
            },
        )
        .unwrap();
        assert_eq!(f.payload()[0], 0x4F);
        assert_eq!(SdoAbort::from_code(0x0602_0000), SdoAbort::NoObject);
    }

    #[test]
    fn config_sequence_and_sequencer() {
        let s = DriveSetup {
            node: 1,
            rated_torque_nm: 2.5,
            heartbeat_ms: 100,
            cycle_us: 1000,
            sync_window_us: 400,
            fd: false,
        };
        let seq = config_sequence(&s).unwrap();
        assert!(seq.contains(&w(0x6060, 0, 10, 1)));
        assert!(seq.contains(&w(0x6076, 0, 2500, 4)));
        assert!(seq.contains(&w(0x1A01, 1, 0x606C_0020, 4)));
        let n = seq.len();
        let mut sq = SdoSequencer::new(1, seq);
        for _ in 0..n {
            let SdoProgress::Send(f) = sq.poll().unwrap() else {
                panic!()
            };
            assert_eq!(sq.poll().unwrap(), SdoProgress::Waiting);
            let (_, SdoRequest::Download { at, .. }) = decode_sdo_request(&f).unwrap() else {
                panic!()
            };
            let ack = encode_sdo_response(1, &SdoResponse::DownloadAck { at }).unwrap();
            assert_eq!(sq.on_frame(&ack), Ok(true));
        }
        assert_eq!(sq.poll().unwrap(), SdoProgress::Done);
        let mut sq = SdoSequencer::new(1, vec![w(0x6060, 0, 10, 1)]);
        sq.poll().unwrap();
        let ab = encode_sdo_response(
            1,
            &SdoResponse::Abort {
                at: obj::MODE,
                abort: SdoAbort::ValueTooHigh,
            },
        )
        .unwrap();
        assert_eq!(
            sq.on_frame(&ab),
            Err(SdoError::Aborted {
                node: 1,
                at: obj::MODE,
                abort: SdoAbort::ValueTooHigh
            })
        );
    }

    #[test]
    fn scaling() {
        let s = Scaling {
            counts_per_rad: 1000.0,
            rated_torque_nm: 10.0,
            direction: -1,
            offset_rad: 0.5,
        };
        s.validate().unwrap();
        assert_eq!(s.position_rad(1000), -0.5);
        assert_eq!(s.counts_from_rad(-0.5), Ok(1000));
        assert_eq!(s.torque_permille(1.0), Ok(-100));
        assert_eq!(s.torque_nm(-100), 1.0);
        assert_eq!(s.torque_permille(1e9), Ok(-32767));
        assert!(s.torque_permille(f64::NAN).is_err());
        assert!(Scaling { direction: 0, ..s }.validate().is_err());
    }
}
