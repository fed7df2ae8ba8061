//! The URDF loader (`toptrack_rt::urdf::parse_str`) on arbitrary text: an error or a chain,
//! never a panic, a stack overflow or a run past libFuzzer's timeout (deep nesting is refused
//! by the streaming pre-scan before urdf-rs parses); a chain also builds its core model.
#![no_main]

use libfuzzer_sys::fuzz_target;
use toptrack_tools_fuzz::urdf;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(chain) = urdf::parse_str(text) {
        if chain.dof() <= 8 {
            let _ = chain.robot::<8>([0.0, 0.0, -9.81]);
        }
        let _ = chain.robot::<6>([0.0, 0.0, -9.81]);
    }
});
