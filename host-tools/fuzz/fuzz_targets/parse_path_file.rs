//! Path files (`toptrack_tools::pathfile::PathFile::parse`) on arbitrary text: an error, or a
//! checked file whose spline builds (or says why not).
#![no_main]

use libfuzzer_sys::fuzz_target;
use toptrack_tools_fuzz::pathfile::PathFile;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(f) = PathFile::parse(text) {
        let _ = f.knots();
        if f.dof() <= 8 {
            let _ = f.spline::<8>();
        }
    }
});
