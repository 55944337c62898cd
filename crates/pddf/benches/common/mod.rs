//! What the benches share: saying which SIMD kernels ran, and measuring the portable
//! path too on a machine that has faster ones.

/// Prints the kernels in use; on a machine with AVX-512 (and unless this run is already
/// the portable one) runs this bench again with `PDDF_SIMD=portable` after `body`, so the
/// figure of a machine without AVX-512 is printed beside this one's.
pub fn with_portable_rerun(body: impl FnOnce()) {
    let level = pddf::simd::Level::detect();
    println!("SIMD: {}", level.describe());
    body();
    if level != pddf::simd::Level::Portable && std::env::var_os("PDDF_SIMD").is_none() {
        println!("\nThe same with PDDF_SIMD=portable (what a processor without AVX-512 runs):");
        let me = std::env::current_exe().expect("the bench's own path");
        let status = std::process::Command::new(me)
            .args(std::env::args_os().skip(1))
            .env("PDDF_SIMD", "portable")
            .status()
            .expect("re-running the bench");
        assert!(status.success(), "the portable re-run failed");
    }
}
