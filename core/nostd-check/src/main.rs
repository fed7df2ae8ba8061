//! Links `toptrack-core` into a `#![no_std]` binary: if any dependency drags in `std`, its
//! `panic_impl` collides with the one below (E0152) and the build fails.
#![no_std]
#![no_main]
#![forbid(unsafe_code)]

use toptrack_core as _;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop()
    }
}
