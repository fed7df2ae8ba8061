//! Write small valid table files (the fuzz corpus seeds): `cargo run -p toptrack-core
//! --example table_seed -- <dir>`.

#[path = "../tests/common/table_gen.rs"]
mod table_gen;

use table_gen::{OwnedTable, Rng, Shape};

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "core/fuzz/corpus/parse_table".into());
    std::fs::create_dir_all(&dir).expect("create corpus dir");
    let shapes = [
        ("seed_dof6_n8_full.topt", Shape::full(6, 8, 2)),
        (
            "seed_dof1_n1_min.topt",
            Shape {
                dof: 1,
                n_stages: 1,
                n_segments: 1,
                robust: false,
                acceleration: false,
                interpolation: true,
                duration: false,
                coverage: false,
                grasp: false,
            },
        ),
        ("seed_dof2_n4.topt", Shape::full(2, 4, 3)),
    ];
    for (i, (name, shape)) in shapes.into_iter().enumerate() {
        let bytes = OwnedTable::random(&mut Rng(i as u64 + 1), shape).encode();
        let path = std::path::Path::new(&dir).join(name);
        std::fs::write(&path, &bytes).expect("write seed");
        println!("{} ({} bytes)", path.display(), bytes.len());
    }
}
