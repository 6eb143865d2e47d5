//! Links the firmware simulator as a freestanding static executable: no C
//! runtime start files, no libc, no dynamic loader. `_start` and the memory
//! intrinsics come from `src/rt.rs`.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=assets");
    println!("cargo:rerun-if-changed=../models/cactus/model.pg3d");
    println!("cargo:rerun-if-changed=../models/cactus/cactus.pgbk");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("x86_64-") && target.contains("-linux") {
        for arg in ["-nostartfiles", "-nostdlib", "-static", "-no-pie", "-Wl,--gc-sections"] {
            println!("cargo:rustc-link-arg-bins={arg}");
        }
    }
}
