//! The instruction-set check at start-up: the workspace builds for x86-64-v3
//! (`.cargo/config.toml`), and a binary run on a CPU without those instructions would die of
//! `SIGILL` somewhere in its first vector loop. The binaries call [`require`] first and exit with
//! its message instead.

/// The x86-64 features this binary was compiled to use that the CPU it runs on lacks, in the
/// order of the x86-64 levels (v2, then v3).
pub fn missing_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut missing = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! require {
            ($($feature:tt),*) => {$(
                if cfg!(target_feature = $feature) && !std::arch::is_x86_feature_detected!($feature) {
                    missing.push($feature);
                }
            )*};
        }
        require!(
            "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx", "avx2", "bmi1", "bmi2", "f16c",
            "fma", "lzcnt", "movbe"
        );
    }
    missing
}

/// `Err` with what to do when the CPU lacks a feature this binary was compiled for.
pub fn check() -> Result<(), String> {
    let missing = missing_features();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(message(&missing))
    }
}

/// [`check`] for a binary's `main`: prints the error and exits with status 1 when the CPU
/// lacks a feature, so that nothing compiled for the features runs.
pub fn require() {
    if let Err(e) = check() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn message(missing: &[&str]) -> String {
    format!(
        "this CPU lacks {}, which this build uses: it was compiled for x86-64-v3 (Intel \
         Haswell / AMD Excavator or later, .cargo/config.toml). Rebuild for this CPU with \
         RUSTFLAGS=\"-C target-cpu=native\" cargo build --release",
        missing.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The machine that builds and tests the workspace can run what it built: a build for
    /// more than the CPU has (say `target-cpu=x86-64-v4` on an AVX2 machine) fails here.
    #[test]
    fn the_build_machine_has_every_feature_the_build_uses() {
        assert_eq!(missing_features(), Vec::<&str>::new());
        assert_eq!(check(), Ok(()));
    }

    #[test]
    fn the_message_names_the_missing_features_and_the_fix() {
        let m = message(&["avx2", "fma"]);
        assert!(m.contains("lacks avx2, fma"), "{m}");
        assert!(m.contains("RUSTFLAGS=\"-C target-cpu=native\""), "{m}");
    }
}
