//! Links the firmware: on x86-64 Linux as a freestanding static executable
//! (no C runtime start files, no libc, no dynamic loader; `_start` and the
//! memory intrinsics come from `src/rt/linux.rs`); on a bare-metal Arm
//! target with the memory map `cortex-m7.ld` (vector table and reset
//! handler in `src/rt/cortex_m.rs`).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=assets");
    println!("cargo:rerun-if-changed=cortex-m7.ld");
    println!("cargo:rerun-if-changed=../models/cactus/model.pg3d");
    println!("cargo:rerun-if-changed=../models/cactus/cactus.pgbk");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("x86_64-") && target.contains("-linux") {
        for arg in ["-nostartfiles", "-nostdlib", "-static", "-no-pie", "-Wl,--gc-sections"] {
            println!("cargo:rustc-link-arg-bins={arg}");
        }
    } else if target.starts_with("thumbv7em-") {
        let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
        println!("cargo:rustc-link-arg-bins=-T{dir}/cortex-m7.ld");
        println!("cargo:rustc-link-arg-bins=--gc-sections");
    }
}
