//! Scripted transport for tests (filled in below).
