//! `TableView::parse` on arbitrary bytes; when it parses, every accessor is exercised.
//! It must never panic, overflow or read out of bounds.
#![no_main]

#[path = "../../tests/common/exercise.rs"]
mod exercise;

use exercise::{exercise, fix_crc};
use libfuzzer_sys::fuzz_target;
use toptrack_core::table::{CRC_OFFSET, TableView};

fuzz_target!(|data: &[u8]| {
    let _ = TableView::file_len(data);
    if let Ok(v) = TableView::parse(data) {
        std::hint::black_box(exercise(&v));
    }
    // Almost every mutation fails the CRC; parse a copy with the CRC recomputed too, so the
    // directory and value checks behind it get fuzzed as well.
    if data.len() >= CRC_OFFSET + 4 {
        let mut fixed = data.to_vec();
        fix_crc(&mut fixed);
        if let Ok(v) = TableView::parse(&fixed) {
            std::hint::black_box(exercise(&v));
        }
    }
});
