//! iceoryx2 transport (filled in below).
