//! The smallest runtime a freestanding x86-64 Linux program needs: an entry
//! point, two system calls, the memory intrinsics the compiler may emit calls
//! to, and a panic handler. Here Linux stands in for a board support
//! package; everything above it is the same code the Cortex-M7 build runs.
//!
//! All `unsafe` of the firmware lives here, each block stating what makes it
//! sound.

use core::arch::{asm, global_asm};

/// Bytes of the firmware's own stack (in `.bss`, as a board's linker script
/// would reserve it): the Cortex-M7 build's, so that a stack overflow here
/// would be one there.
const STACK_SIZE: usize = 64 * 1024;

/// Bytes of the firmware's stack.
pub fn stack_size() -> usize {
    STACK_SIZE
}

/// The byte the stack is painted with before `main`, to measure its peak.
const PAINT: u8 = 0xA5;

/// The stack. Only `_start` (which paints it and points `rsp` at its end)
/// and [`stack_peak`] (which reads it) touch it directly.
#[no_mangle]
static mut FIRMWARE_STACK: [u8; STACK_SIZE] = [0; STACK_SIZE];

// Entry point. Paint the static stack with `PAINT` (`rep stosb` leaves rdi
// at its end), switch to it, keep the 16-byte alignment the SysV ABI wants
// at a call, clear the frame pointer (end of backtraces), never return.
global_asm!(
    ".globl _start",
    "_start:",
    "lea rdi, [rip + {stack}]",
    "mov rcx, {size}",
    "mov al, {paint}",
    "rep stosb",
    "mov rsp, rdi",
    "and rsp, -16",
    "xor ebp, ebp",
    "call {main}",
    "ud2",
    stack = sym FIRMWARE_STACK,
    size = const STACK_SIZE,
    paint = const PAINT,
    main = sym crate::firmware_main,
);

/// Peak stack use so far: the bytes below the top no longer painted.
pub fn stack_peak() -> usize {
    let base = (&raw const FIRMWARE_STACK).cast::<u8>();
    let mut untouched = 0;
    while untouched < STACK_SIZE {
        // SAFETY: `untouched < STACK_SIZE`, inside the static; a volatile
        // read of plain bytes (the live frames are far above the painted
        // region being scanned, and bytes are never torn).
        let byte = unsafe { base.add(untouched).read_volatile() };
        if byte != PAINT {
            break;
        }
        untouched += 1;
    }
    STACK_SIZE - untouched
}

/// No tick counter here (the figures are the Cortex-M7's).
pub fn start_ticks() {}

/// None: see [`start_ticks`].
pub fn ticks() -> Option<u32> {
    None
}

const SYS_WRITE: usize = 1;
const SYS_EXIT_GROUP: usize = 231;

/// Writes all of `bytes` to file descriptor `fd`; returns false on error.
pub fn write_all(fd: usize, mut bytes: &[u8]) -> bool {
    while !bytes.is_empty() {
        let ret: isize;
        // SAFETY: `write(2)` reads `len` bytes from a pointer we own for the
        // duration of the call; rcx and r11 are clobbered by `syscall`.
        unsafe {
            asm!(
                "syscall",
                inlateout("rax") SYS_WRITE as isize => ret,
                in("rdi") fd,
                in("rsi") bytes.as_ptr(),
                in("rdx") bytes.len(),
                lateout("rcx") _,
                lateout("r11") _,
                options(nostack),
            );
        }
        if ret <= 0 {
            return false;
        }
        bytes = &bytes[(ret as usize).min(bytes.len())..];
    }
    true
}

/// Ends the process with `code`.
pub fn exit(code: i32) -> ! {
    // SAFETY: `exit_group(2)` takes an integer and does not return.
    unsafe {
        asm!(
            "syscall",
            in("rax") SYS_EXIT_GROUP,
            in("rdi") code as isize,
            options(noreturn, nostack),
        );
    }
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    // The core never panics on any input; reaching this is a bug.
    write_all(2, b"procgen3d-firmware-sim: panic\n");
    exit(101)
}

// Memory intrinsics. Without libc someone must define them; `rep movsb` and
// `rep stosb` are fast on every x86-64 since Ivy Bridge (ERMSB) and cannot be
// turned back into calls to themselves by the optimiser.

/// # Safety
/// `dst` and `src` valid for `n` bytes and not overlapping.
#[no_mangle]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    // SAFETY: the caller's contract is exactly `rep movsb`'s.
    unsafe {
        asm!("rep movsb", inout("rcx") n => _, inout("rdi") dst => _, inout("rsi") src => _, options(nostack, preserves_flags));
    }
    dst
}

/// # Safety
/// `dst` and `src` valid for `n` bytes; they may overlap.
#[no_mangle]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize).wrapping_sub(src as usize) >= n {
        // Forward copy is safe: dst is before src or past its end.
        // SAFETY: as memcpy; a forward copy reads each byte before it is overwritten.
        unsafe { memcpy(dst, src, n) }
    } else {
        // SAFETY: copy backwards from the last byte with the direction flag set,
        // restoring it afterwards as the ABI requires.
        unsafe {
            asm!(
                "std",
                "rep movsb",
                "cld",
                inout("rcx") n => _,
                inout("rdi") dst.add(n - 1) => _,
                inout("rsi") src.add(n - 1) => _,
                options(nostack),
            );
        }
        dst
    }
}

/// # Safety
/// `dst` valid for `n` bytes.
#[no_mangle]
pub unsafe extern "C" fn memset(dst: *mut u8, value: i32, n: usize) -> *mut u8 {
    // SAFETY: the caller guarantees `n` writable bytes at `dst`.
    unsafe {
        asm!("rep stosb", inout("rcx") n => _, inout("rdi") dst => _, in("al") value as u8, options(nostack, preserves_flags));
    }
    dst
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[no_mangle]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        // SAFETY: `i < n` and both regions hold `n` bytes.
        let (x, y) = unsafe { (*a.add(i), *b.add(i)) };
        if x != y {
            return x as i32 - y as i32;
        }
        i += 1;
    }
    0
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[no_mangle]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    // SAFETY: same contract as memcmp.
    unsafe { memcmp(a, b, n) }
}
