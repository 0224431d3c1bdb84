//! libFuzzer entry point of the `roi_json` target (see `phyllo_fuzz::TARGETS`).
#![no_main]

#[global_allocator]
static ALLOC: phyllo_fuzz_targets::Limited = phyllo_fuzz_targets::Limited;

libfuzzer_sys::fuzz_target!(|data: &[u8]| phyllo_fuzz::text::roi_json(data));
