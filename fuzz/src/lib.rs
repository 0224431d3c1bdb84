//! The allocator of the fuzz binaries: the system allocator, counting live bytes and
//! aborting (a crash libFuzzer records, with the input) when a parser holds more than
//! [`LIMIT_BYTES`]. libFuzzer's own `-malloc_limit_mb` needs a sanitizer's allocator, which
//! the stable toolchain's `-s none` builds do not have.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The most the Rust side of a fuzz binary may hold at once, reserved or written: 320 MiB.
/// The targets decode images of at most 4 megapixels (48 MiB as RGB f32) from inputs of at
/// most 64 KiB; the `tiff` crate may reserve (not touch) up to its default 256 MiB decoding
/// buffer for a tag's declared count while it opens a BigTIFF, before phyllo's limits apply
/// (phyllo checks classic TIFF headers first: `check_tiff_ifd`). Resident memory, what the
/// broken-file corpus measures, stays far lower.
pub const LIMIT_BYTES: usize = 320 << 20;

static LIVE: AtomicUsize = AtomicUsize::new(0);

/// The counting allocator.
pub struct Limited;

fn grow(by: usize) {
    let live = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    if live > LIMIT_BYTES {
        // No allocation here: write a fixed message and abort.
        let msg = b"phyllo-fuzz: over the 320 MiB allocation limit\n";
        let _ = std::io::Write::write_all(&mut std::io::stderr(), msg);
        std::process::abort();
    }
}

// SAFETY: every call is forwarded to the system allocator with the same arguments; the
// counter is only arithmetic on the sizes.
unsafe impl GlobalAlloc for Limited {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grow(layout.size());
        // SAFETY: forwarded as called.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        grow(layout.size());
        // SAFETY: forwarded as called.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded as called.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            grow(new_size - layout.size());
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        // SAFETY: forwarded as called.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
