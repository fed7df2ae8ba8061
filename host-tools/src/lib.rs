//! Library side of the `toptrack` host tools: instance loading and the commands, so that
//! integration tests can call them without spawning the binary.
