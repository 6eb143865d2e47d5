//! The runtime of a bare-metal Cortex-M7: the vector table, a reset
//! handler, output and exit over Arm semihosting, and a panic handler.
//!
//! Memory comes from `cortex-m7.ld` (internal flash at 0, SRAM at
//! `0x2000_0000`, the stack at SRAM's top, below it `.data` and `.bss`).
//! The reset handler is assembly because it runs before the FPU is on and
//! before `.data` and `.bss` hold their values, when compiled code may not
//! run: it turns on the FPU (CPACR, coprocessors 10 and 11), copies
//! `.data` from flash, zeroes `.bss`, paints the stack below the current
//! stack pointer with [`PAINT`] and calls [`crate::firmware_main`].
//!
//! Semihosting (`bkpt 0xab`, the debugger's or emulator's file I/O) stands
//! in for a board's UART: QEMU runs it with `-semihosting-config
//! enable=on,target=native,chardev=…`, so the records go byte for byte to
//! the chardev's file.
//!
//! All `unsafe` of this runtime lives here, each block stating what makes
//! it sound.

use core::arch::{asm, global_asm};
use core::sync::atomic::{AtomicI32, Ordering};

/// The word the stack is painted with before `main`, to measure its peak.
const PAINT: u32 = 0xA5A5_A5A5;

extern "C" {
    // From the linker script: the stack is `[__stack_bottom, __stack_top)`.
    static __stack_bottom: u8;
    static __stack_top: u8;
}

// The vector table (at flash's start, where the core reads the initial
// stack pointer and the reset vector) and the reset handler. Exceptions
// 2–15 all go to `fault`, which reports and stops: this firmware enables no
// interrupts, so reaching one is a bug (a bus fault, an undefined
// instruction, a division by zero trap).
global_asm!(
    ".section .vectors, \"a\", %progbits",
    ".global __vectors",
    "__vectors:",
    ".word __stack_top",
    ".word __reset",
    ".rept 14",
    ".word {fault}",
    ".endr",
    "",
    ".section .text.reset, \"ax\", %progbits",
    ".global __reset",
    ".type __reset, %function",
    ".thumb_func",
    "__reset:",
    // FPU on: CPACR |= 0xF << 20, then wait for it to take effect.
    "ldr r0, =0xE000ED88",
    "ldr r1, [r0]",
    "orr r1, r1, #0xF00000",
    "str r1, [r0]",
    "dsb",
    "isb",
    // .data from its load address in flash.
    "ldr r0, =__sdata",
    "ldr r1, =__edata",
    "ldr r2, =__sidata",
    "1:",
    "cmp r0, r1",
    "bhs 2f",
    "ldr r3, [r2], #4",
    "str r3, [r0], #4",
    "b 1b",
    "2:",
    // .bss zeroed.
    "ldr r0, =__sbss",
    "ldr r1, =__ebss",
    "movs r3, #0",
    "3:",
    "cmp r0, r1",
    "bhs 4f",
    "str r3, [r0], #4",
    "b 3b",
    "4:",
    // The stack painted from its bottom up to the stack pointer.
    "ldr r0, =__stack_bottom",
    "mov r1, sp",
    "ldr r3, ={paint}",
    "5:",
    "cmp r0, r1",
    "bhs 6f",
    "str r3, [r0], #4",
    "b 5b",
    "6:",
    "bl {main}",
    "udf #0",
    ".ltorg",
    fault = sym fault,
    paint = const PAINT,
    main = sym crate::firmware_main,
);

/// Every exception but reset: report and stop.
extern "C" fn fault() -> ! {
    write_all(2, b"procgen3d-firmware-sim: fault exception\n");
    exit(102)
}

/// Bytes of the stack the linker script reserved (the SRAM left over).
pub fn stack_size() -> usize {
    (&raw const __stack_top) as usize - (&raw const __stack_bottom) as usize
}

/// Peak stack use so far: the bytes below the top no longer painted.
pub fn stack_peak() -> usize {
    let base = (&raw const __stack_bottom).cast::<u32>();
    let words = stack_size() / 4;
    let mut untouched = 0;
    while untouched < words {
        // SAFETY: `untouched < words`, inside the stack region the linker
        // script reserved (4-aligned); a volatile read of a plain word far
        // below the live frames.
        let word = unsafe { base.add(untouched).read_volatile() };
        if word != PAINT {
            break;
        }
        untouched += 1;
    }
    stack_size() - 4 * untouched
}

/// The board's first CMSDK APB timer (mps2-an500: at `0x4000_0000`,
/// counting down at the 25 MHz system clock): CTRL, VALUE, RELOAD.
const TIMER_CTRL: *mut u32 = 0x4000_0000 as *mut u32;
const TIMER_VALUE: *mut u32 = 0x4000_0004 as *mut u32;
const TIMER_RELOAD: *mut u32 = 0x4000_0008 as *mut u32;

/// Starts the free-running tick counter (the timer from its maximum down).
pub fn start_ticks() {
    // SAFETY: writes to the timer's memory-mapped registers, which nothing
    // else in this firmware touches.
    unsafe {
        TIMER_RELOAD.write_volatile(u32::MAX);
        TIMER_VALUE.write_volatile(u32::MAX);
        TIMER_CTRL.write_volatile(1);
    }
}

/// Ticks of the 25 MHz system clock since [`start_ticks`] (wrapping after
/// 2³² ticks, 172 s). Under QEMU's `-icount shift=0` one instruction takes
/// one nanosecond of virtual time, so a tick is 40 instructions.
pub fn ticks() -> Option<u32> {
    // SAFETY: a read of the timer's memory-mapped counter.
    let value = unsafe { TIMER_VALUE.read_volatile() };
    Some(u32::MAX - value)
}

/// Semihosting operations used here (Arm's "Semihosting for AArch32 and
/// AArch64", §6).
const SYS_OPEN: u32 = 0x01;
const SYS_WRITE: u32 = 0x05;
const SYS_EXIT: u32 = 0x18;
/// `SYS_EXIT` reasons: a normal exit, and a run-time error.
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;
const ADP_STOPPED_RUN_TIME_ERROR: usize = 0x20023;

/// One semihosting call: operation in r0, argument (usually a pointer to a
/// parameter block) in r1, result in r0.
fn semihost(op: u32, arg: usize) -> i32 {
    let ret: i32;
    // SAFETY: `bkpt 0xab` traps to the host, which reads (and for some
    // operations writes) only the parameter block `arg` points to, owned by
    // the caller for the duration of the call; no register but r0 changes.
    unsafe {
        asm!("bkpt #0xab", inout("r0") op as i32 => ret, in("r1") arg, options(nostack));
    }
    ret
}

/// Host handles of the console for stdout (1) and stderr (2), opened once.
static HANDLES: [AtomicI32; 2] = [AtomicI32::new(-1), AtomicI32::new(-1)];

fn console(fd: usize) -> Option<i32> {
    let slot = HANDLES.get(fd.checked_sub(1)?)?;
    let h = slot.load(Ordering::Relaxed);
    if h >= 0 {
        return Some(h);
    }
    // ":tt" is the console; mode 4 ("w") is its output, 8 ("a") its error.
    let name = b":tt\0";
    let mode = if fd == 1 { 4 } else { 8 };
    let block = [name.as_ptr() as usize, mode, name.len() - 1];
    let h = semihost(SYS_OPEN, block.as_ptr() as usize);
    if h < 0 {
        return None;
    }
    slot.store(h, Ordering::Relaxed);
    Some(h)
}

/// Writes all of `bytes` to the console's output (`fd` 1) or error (2);
/// returns false on error.
pub fn write_all(fd: usize, bytes: &[u8]) -> bool {
    let Some(h) = console(fd) else { return false };
    let block = [h as usize, bytes.as_ptr() as usize, bytes.len()];
    // SYS_WRITE returns the bytes it did not write.
    semihost(SYS_WRITE, block.as_ptr() as usize) == 0
}

/// Stops the machine: a normal exit for 0, an error otherwise (the
/// emulator's exit status is then 0 and 1).
pub fn exit(code: i32) -> ! {
    let reason = if code == 0 {
        ADP_STOPPED_APPLICATION_EXIT
    } else {
        ADP_STOPPED_RUN_TIME_ERROR
    };
    semihost(SYS_EXIT, reason);
    // A debugger may resume after SYS_EXIT; there is nothing to go back to.
    loop {
        // SAFETY: `wfi` only waits for an interrupt.
        unsafe { asm!("wfi", options(nomem, nostack)) };
    }
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    // The core never panics on any input; reaching this is a bug.
    write_all(2, b"procgen3d-firmware-sim: panic\n");
    exit(101)
}
