//! Clarabel's PSD cones call BLAS/LAPACK through `blas-src`/`lapack-src` with no backend
//! selected; link the system OpenBLAS (Debian/Ubuntu: `apt-get install libopenblas-dev`).

fn main() {
    println!("cargo:rustc-link-lib=dylib=openblas");
    println!("cargo:rerun-if-changed=build.rs");
}
