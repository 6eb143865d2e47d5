//! The board support: what differs between the two targets the firmware
//! runs on. Each runtime gives the same things — an entry point that sets
//! up memory and calls [`crate::firmware_main`], [`write_all`], [`exit`],
//! the painted stack's [`stack_peak`] and [`stack_size`], and a tick
//! counter ([`start_ticks`], [`ticks`]; the Cortex-M7's only) — and
//! everything above it is the same code.
//!
//! * `linux`: a freestanding x86-64 Linux process (system calls stand in
//!   for a board's output);
//! * `cortex_m`: a Cortex-M7 (Armv7E-M with single-precision FPU), with a
//!   vector table, a reset handler and output over semihosting, as QEMU's
//!   `mps2-an500` machine runs it (`cortex-m7.ld` is its memory map).

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod linux;
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
pub use linux::*;

#[cfg(all(target_arch = "arm", target_os = "none"))]
mod cortex_m;
#[cfg(all(target_arch = "arm", target_os = "none"))]
pub use cortex_m::*;

#[cfg(not(any(
    all(target_arch = "x86_64", target_os = "linux"),
    all(target_arch = "arm", target_os = "none")
)))]
compile_error!("procgen3d-firmware-sim runs on x86-64 Linux or a bare-metal Cortex-M (thumbv7em-none-eabihf)");
