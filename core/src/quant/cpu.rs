//! CPU feature detection without `std`: `cpuid` for what the processor
//! implements and `xgetbv` for what the operating system saves (AVX state
//! in XCR0 bits 1–2, AVX-512 state in bits 5–7).

/// What the SIMD kernels may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Features {
    /// AVX2 with OS support.
    pub avx2: bool,
    /// 256-bit `vpdpbusd` in its VEX encoding (AVX-VNNI) with OS support.
    pub avx_vnni: bool,
    /// 256-bit `vpdpbusd` in its EVEX encoding (AVX-512 F, VL and VNNI) with
    /// OS support for the AVX-512 state.
    pub avx512_vnni: bool,
}

/// The features, detected once and cached (`cpuid` can cost microseconds
/// under a hypervisor, far too much to repeat per dot product).
pub fn features() -> Features {
    use core::sync::atomic::{AtomicU8, Ordering};
    // Bit 7: detected; bits 0–2: avx2, avx_vnni, avx512_vnni.
    static CACHE: AtomicU8 = AtomicU8::new(0);
    let c = CACHE.load(Ordering::Relaxed);
    if c & 0x80 != 0 {
        return Features {
            avx2: c & 1 != 0,
            avx_vnni: c & 2 != 0,
            avx512_vnni: c & 4 != 0,
        };
    }
    let f = detect();
    CACHE.store(
        0x80 | f.avx2 as u8 | (f.avx_vnni as u8) << 1 | (f.avx512_vnni as u8) << 2,
        Ordering::Relaxed,
    );
    f
}

/// Runs the detection.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn detect() -> Features {
    use core::arch::x86_64::{__cpuid, __cpuid_count};
    // `cpuid` exists on every x86-64 processor and has no side effects.
    let max_leaf = __cpuid(0).eax;
    if max_leaf < 7 {
        return Features::default();
    }
    let l1 = __cpuid(1);
    let l7 = __cpuid_count(7, 0);
    let l71 = __cpuid_count(7, 1);
    let osxsave = l1.ecx & (1 << 27) != 0;
    let avx = l1.ecx & (1 << 28) != 0;
    if !(osxsave && avx) {
        return Features::default();
    }
    let xcr0 = xgetbv0();
    let os_avx = xcr0 & 0b110 == 0b110;
    let os_avx512 = os_avx && xcr0 & 0b1110_0000 == 0b1110_0000;
    let avx2 = os_avx && l7.ebx & (1 << 5) != 0;
    let avx512f = l7.ebx & (1 << 16) != 0;
    let avx512vl = l7.ebx & (1 << 31) != 0;
    let avx512vnni = l7.ecx & (1 << 11) != 0;
    let avx_vnni = os_avx && l71.eax & (1 << 4) != 0;
    let evex_vnni = os_avx512 && avx512f && avx512vl && avx512vnni;
    Features {
        avx2,
        avx_vnni,
        avx512_vnni: evex_vnni,
    }
}

/// Reads XCR0.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
fn xgetbv0() -> u64 {
    let (lo, hi): (u32, u32);
    // SAFETY: only called after cpuid reported OSXSAVE, so `xgetbv` with
    // ecx = 0 is defined; it reads a register and touches no memory.
    unsafe {
        core::arch::asm!("xgetbv", in("ecx") 0u32, out("eax") lo, out("edx") hi, options(nomem, nostack, preserves_flags));
    }
    ((hi as u64) << 32) | lo as u64
}

/// No SIMD kernels off x86-64.
#[cfg(not(target_arch = "x86_64"))]
fn detect() -> Features {
    Features::default()
}
