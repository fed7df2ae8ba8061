//! "Another node" on every bus sending traffic the runner must ignore and count (issue 7,
//! scenario 4): every 2 ms a frame of a known id with the wrong length (the joint's cyclic
//! answer id, 3 bytes), a frame with an unknown id, a remote frame and an error frame
//! (controller problem); every 100 ms a flood of [`FLOOD_FRAMES`] unknown-id frames back to back.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use socketcan::{
    CanDataFrame, CanErrorFrame, CanFrame, CanRemoteFrame, CanSocket, EmbeddedFrame, Socket,
    StandardId,
};
use toptrack_rt::bus::can::cia402::COB_TPDO1;
use toptrack_rt::bus::can::frames::ERR_CLASS_CRTL;

use crate::rig::{Protocol, Rig};

/// Frames per flood burst.
pub const FLOOD_FRAMES: usize = 300;
/// An id no joint uses.
const UNKNOWN_ID: u16 = 0x555;

/// The running flooder threads (one per bus).
pub struct Flooder {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

fn frames_for(rig: &Rig, bus: usize) -> Result<Vec<CanFrame>, String> {
    let sid = |id: u32| StandardId::new(id as u16).ok_or(format!("bad id {id:#x}"));
    let mut v = Vec::new();
    for j in rig.joints.iter().filter(|j| j.bus == bus) {
        let answer_id = match rig.protocol {
            Protocol::Cia402 => COB_TPDO1 + u32::from(j.node),
            Protocol::Mit => 0, // the host id replies arrive on
        };
        let wrong_len = CanDataFrame::new(sid(answer_id)?, &[j.node, 0, 0]).ok_or("frame")?;
        v.push(CanFrame::Data(wrong_len));
    }
    v.push(CanFrame::Data(
        CanDataFrame::new(sid(u32::from(UNKNOWN_ID))?, &[0xA5; 8]).ok_or("frame")?,
    ));
    v.push(CanFrame::Remote(
        CanRemoteFrame::new_remote(sid(u32::from(UNKNOWN_ID))?, 4).ok_or("frame")?,
    ));
    v.push(CanFrame::Error(
        CanErrorFrame::new_error(ERR_CLASS_CRTL, &[0, 0x04, 0, 0, 0, 0, 0, 0])
            .map_err(|e| format!("error frame: {e}"))?,
    ));
    Ok(v)
}

impl Flooder {
    /// Start sending on every bus of the rig.
    ///
    /// # Errors
    /// A socket could not be opened.
    pub fn start(rig: &Rig) -> Result<Self, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for (b, bus) in rig.buses.iter().enumerate() {
            let sock = CanSocket::open(&bus.iface)
                .map_err(|e| format!("flooder socket on {}: {e}", bus.iface))?;
            let frames = frames_for(rig, b)?;
            let flood = CanFrame::Data(
                CanDataFrame::new(StandardId::new(UNKNOWN_ID).ok_or("id")?, &[0x5A; 8])
                    .ok_or("frame")?,
            );
            let stop = stop.clone();
            threads.push(std::thread::spawn(move || {
                let mut tick = 0u32;
                while !stop.load(Ordering::Relaxed) {
                    for f in &frames {
                        let _ = sock.write_frame(f);
                    }
                    if tick.is_multiple_of(50) {
                        for _ in 0..FLOOD_FRAMES {
                            let _ = sock.write_frame(&flood);
                        }
                    }
                    tick += 1;
                    std::thread::sleep(Duration::from_millis(2));
                }
            }));
        }
        Ok(Self { stop, threads })
    }

    /// Stop the threads.
    pub fn finish(self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads {
            let _ = t.join();
        }
    }
}
