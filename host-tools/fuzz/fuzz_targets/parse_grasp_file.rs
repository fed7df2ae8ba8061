//! Grasp files (`toptrack_tools::grasp_file::Grasp::parse`) on arbitrary text: an error, or a
//! checked grasp whose object's wrench under a fixed motion is finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use toptrack_tools_fuzz::grasp_file::Grasp;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(g) = Grasp::parse(text) {
        let w = g
            .object
            .required_wrench([1.0, -2.0, 0.5], [10.0, 0.0, -5.0], [3.0, 1.0, -2.0], [0.0, 0.0, 9.81]);
        assert!(w.iter().all(|v| v.is_finite()), "{w:?}");
    }
});
