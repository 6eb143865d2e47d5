//! Build-time kernel choice: `procgen3d_dsp` is set for targets whose every
//! core has Armv7E-M's DSP extension (Cortex-M4 and M7: `thumbv7em-*`).
//! Rust has no stable `target_feature = "dsp"` to test instead, and a
//! Cortex-M cannot detect its extensions at run time the way `cpuid` does.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo::rustc-check-cfg=cfg(procgen3d_dsp)");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv7em-") {
        println!("cargo:rustc-cfg=procgen3d_dsp");
    }
}
