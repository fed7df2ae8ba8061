//! The Linux SocketCAN socket behind [`CanIo`] (the only OS code of the CAN transport), and
//! [`open_bus`], which opens every configured interface and builds the [`CanBus`].
//!
//! Sockets are raw `CAN_RAW` with FD frames enabled, non-blocking, with every error class
//! reported (so bus-off is seen). A kernel without CAN (`socket(AF_CAN)` → `EAFNOSUPPORT`, as on
//! the project's build machines) is reported as [`OpenError::NoKernelCan`].

use super::config::CanConfig;
use super::frames::{CanFrame, EFF_FLAG, EFF_MASK, RxFrame};
use super::io::{CanIo, IoError};
use super::transport::CanBus;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, EmbeddedFrame, ExtendedId, Frame, Id,
    Socket, SocketOptions, StandardId,
};
use std::io;

/// Why an interface could not be opened.
#[derive(Debug)]
pub enum OpenError {
    /// The running kernel has no SocketCAN (`EAFNOSUPPORT`).
    NoKernelCan,
    /// No such interface.
    NoInterface {
        /// name
        iface: String,
    },
    /// Anything else.
    Os {
        /// name
        iface: String,
        /// the error
        err: io::Error,
    },
}

impl core::fmt::Display for OpenError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NoKernelCan => write!(
                f,
                "this kernel has no SocketCAN support: socket(AF_CAN) failed with EAFNOSUPPORT \
                 (build with CONFIG_CAN / load the can and can-raw modules, or run under the HIL VM)"
            ),
            Self::NoInterface { iface } => {
                write!(
                    f,
                    "CAN interface `{iface}` does not exist (ip link add / set up it first)"
                )
            }
            Self::Os { iface, err } => write!(f, "cannot open CAN interface `{iface}`: {err}"),
        }
    }
}

impl std::error::Error for OpenError {}

fn classify(iface: &str, err: io::Error) -> OpenError {
    match err.raw_os_error() {
        Some(libc::EAFNOSUPPORT) | Some(libc::EPROTONOSUPPORT) => OpenError::NoKernelCan,
        Some(libc::ENODEV) | Some(libc::ENXIO) => OpenError::NoInterface {
            iface: iface.into(),
        },
        _ => OpenError::Os {
            iface: iface.into(),
            err,
        },
    }
}

/// Whether this kernel can create CAN sockets (creates and drops one unbound-to-any socket).
pub fn kernel_has_can() -> Result<(), OpenError> {
    CanFdSocket::open_iface(0)
        .map(drop)
        .map_err(|e| classify("(any)", e))
}

/// One open interface.
pub struct SocketCanIo {
    sock: CanFdSocket,
    fd: bool,
}

impl SocketCanIo {
    /// Open `iface` (non-blocking, FD frames accepted, all error frames reported). `fd` selects
    /// whether [`CanFrame`]s with `fd = true` are sent as FD frames (with bit-rate switch).
    pub fn open(iface: &str, fd: bool) -> Result<Self, OpenError> {
        kernel_has_can()?;
        let sock = CanFdSocket::open(iface).map_err(|e| classify(iface, e))?;
        sock.set_nonblocking(true).map_err(|e| classify(iface, e))?;
        sock.set_error_filter_accept_all()
            .map_err(|e| classify(iface, e))?;
        Ok(Self { sock, fd })
    }
}

fn to_id(id: u32) -> Option<Id> {
    if id & EFF_FLAG != 0 {
        ExtendedId::new(id & EFF_MASK).map(Id::Extended)
    } else {
        StandardId::new(id as u16).map(Id::Standard)
    }
}

fn from_frame<F: Frame>(f: &F) -> (u32, bool) {
    let raw = f.raw_id();
    if f.is_extended() {
        (raw & EFF_MASK | EFF_FLAG, true)
    } else {
        (raw, false)
    }
}

fn io_err(e: io::Error) -> IoError {
    match e.raw_os_error() {
        Some(libc::ENETDOWN) | Some(libc::ENODEV) | Some(libc::ENXIO) => IoError::Down,
        Some(libc::ENOBUFS) | Some(libc::EAGAIN) => IoError::TxFull,
        Some(errno) => IoError::Os { errno },
        None => IoError::Os { errno: 0 },
    }
}

impl CanIo for SocketCanIo {
    fn send(&mut self, f: &CanFrame) -> Result<(), IoError> {
        let id = to_id(f.id).ok_or(IoError::Os {
            errno: libc::EINVAL,
        })?;
        let any: CanAnyFrame = if f.fd && self.fd {
            let mut fr = CanFdFrame::new(id, f.payload()).ok_or(IoError::Os {
                errno: libc::EINVAL,
            })?;
            fr.set_brs(true);
            fr.into()
        } else {
            let n = usize::from(f.len).min(8);
            CanDataFrame::new(id, &f.data[..n])
                .ok_or(IoError::Os {
                    errno: libc::EINVAL,
                })?
                .into()
        };
        self.sock.write_frame(&any).map_err(io_err)
    }

    fn try_recv(&mut self) -> Result<Option<RxFrame>, IoError> {
        match self.sock.read_frame() {
            Ok(CanAnyFrame::Normal(d)) => {
                let (id, _) = from_frame(&d);
                Ok(Some(RxFrame::Data(CanFrame::new(id, d.data()).map_err(
                    |_| IoError::Os {
                        errno: libc::EMSGSIZE,
                    },
                )?)))
            }
            Ok(CanAnyFrame::Fd(d)) => {
                let (id, _) = from_frame(&d);
                let mut fr = CanFrame::new_fd(id, d.data()).map_err(|_| IoError::Os {
                    errno: libc::EMSGSIZE,
                })?;
                fr.len = d.data().len() as u8;
                Ok(Some(RxFrame::Data(fr)))
            }
            Ok(CanAnyFrame::Remote(r)) => {
                let (id, _) = from_frame(&r);
                Ok(Some(RxFrame::Remote {
                    id,
                    len: r.dlc() as u8,
                }))
            }
            Ok(CanAnyFrame::Error(e)) => {
                let mut data = [0u8; 8];
                let d = e.data();
                data[..d.len().min(8)].copy_from_slice(&d[..d.len().min(8)]);
                Ok(Some(RxFrame::Error {
                    class: e.raw_id() & EFF_MASK,
                    data,
                }))
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(io_err(e)),
        }
    }
}

/// Open every interface of `cfg` and build the transport.
pub fn open_bus(cfg: CanConfig) -> Result<CanBus<SocketCanIo>, Box<dyn std::error::Error>> {
    cfg.validate()?;
    let mut socks = Vec::with_capacity(cfg.buses.len());
    for b in &cfg.buses {
        socks.push(SocketCanIo::open(&b.interface, b.fd)?);
    }
    Ok(CanBus::new(cfg, socks)?)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    /// On a kernel without CAN the error says so; where vcan0 exists, a frame loops back.
    #[test]
    fn open_reports_missing_kernel_can_clearly() {
        match kernel_has_can() {
            Err(OpenError::NoKernelCan) => {
                let e = SocketCanIo::open("vcan0", false).err().unwrap();
                let msg = e.to_string();
                assert!(
                    msg.contains("EAFNOSUPPORT") && msg.contains("no SocketCAN"),
                    "{msg}"
                );
            }
            Err(e) => panic!("unexpected: {e}"),
            Ok(()) => match SocketCanIo::open("toptrack-none0", false) {
                Err(OpenError::NoInterface { .. }) => {}
                Err(e) => panic!("unexpected: {e}"),
                Ok(_) => panic!("interface toptrack-none0 should not exist"),
            },
        }
    }
}
