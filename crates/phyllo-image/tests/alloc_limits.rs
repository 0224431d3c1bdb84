//! A forged header must not make the decoder allocate the buffer it declares.
//!
//! This test binary counts every allocation with a wrapping global allocator and checks the
//! peak while each forged file is read.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{png_header, scratch, tiff_header};

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// Counting allocations needs a `GlobalAlloc`, whose methods are unsafe by definition. The impl
// forwards to `System` unchanged and only updates two atomics, so it upholds the same contract.
#[expect(
    unsafe_code,
    reason = "a global allocator is the only way to observe peak allocation"
)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(now, Ordering::SeqCst);
        // SAFETY: same layout, forwarded to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn huge_headers_allocate_almost_nothing() {
    let dir = scratch("alloc_limits");
    let jpeg_sof: Vec<u8> = {
        // SOI, then a baseline SOF0 declaring 65535 × 65535 × 3 components, then EOI.
        let mut v = vec![
            0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x11, 8, 0xFF, 0xFF, 0xFF, 0xFF, 3,
        ];
        v.extend([1, 0x11, 0, 2, 0x11, 0, 3, 0x11, 0]);
        v.extend([0xFF, 0xD9]);
        v
    };
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("huge.png", png_header(100_000, 100_000)),
        ("huge.pgm", b"P5\n100000 100000\n255\n".to_vec()),
        ("huge.pfm", b"PF\n100000 100000\n-1\n".to_vec()),
        ("huge.tif", tiff_header(100_000, 100_000)),
        ("huge.jpg", jpeg_sof),
    ];
    for (name, bytes) in cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).expect("write");
        let base = CURRENT.load(Ordering::SeqCst);
        PEAK.store(base, Ordering::SeqCst);
        let result = phyllo_image::io::read(&p);
        let peak = PEAK.load(Ordering::SeqCst) - base;
        assert!(result.is_err(), "{name} must be refused");
        assert!(
            peak < 4 << 20,
            "{name}: reading the forged header allocated {peak} bytes"
        );
    }
}
