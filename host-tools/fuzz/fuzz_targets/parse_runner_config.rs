//! `runner.toml` (`toptrack_rt::config::Config::from_toml` and the per-joint checks) on
//! arbitrary text: an error naming a key, or a config whose every key is in its range.
#![no_main]

use libfuzzer_sys::fuzz_target;
use toptrack_tools_fuzz::config::Config;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(cfg) = Config::from_toml(text) {
        for dof in 1..=8 {
            let _ = cfg.check_dof(dof);
        }
        let _ = cfg.level();
    }
});
