//! The built `rled` binary links no BLAS/LAPACK shared library: Clarabel's PSD cones get
//! their routines from the `rled-blas` crate, so a machine with only the Rust toolchain
//! can build and run it.

use std::process::Command;

#[test]
fn rled_links_no_blas_or_lapack_shared_library() {
    let bin = env!("CARGO_BIN_EXE_rled");
    let out = match Command::new("ldd").arg(bin).output() {
        Ok(out) => out,
        Err(e) => {
            println!("note: `ldd` is not available ({e}); the shared-library check is skipped");
            return;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout).to_lowercase();
    assert!(
        out.status.success(),
        "ldd {bin} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // ldd answered about a dynamic executable: it lists the C library.
    assert!(text.contains("libc."), "unexpected ldd output:\n{text}");
    for name in ["blas", "lapack", "gfortran"] {
        assert!(!text.contains(name), "rled links a {name} library:\n{text}");
    }
}
