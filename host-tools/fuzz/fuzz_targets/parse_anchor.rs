//! Anchor instances (`toptrack_tools::anchor::AnchorInstance::parse`) on arbitrary text: an
//! error, or a checked instance whose grid and coefficients can be built without allocating
//! more than its (bounded) N and breakpoints.
#![no_main]

use libfuzzer_sys::fuzz_target;
use toptrack_tools_fuzz::anchor::AnchorInstance;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(inst) = AnchorInstance::parse(text) {
        std::hint::black_box(inst.gridpoints());
        if inst.dof <= 8 {
            std::hint::black_box(inst.segment_coefficients::<8>());
        }
    }
});
