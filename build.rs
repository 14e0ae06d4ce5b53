//! Gives simrig's binaries (and tests, benches) an rpath to libtorch's lib folder, so they run
//! without LD_LIBRARY_PATH; with `--features cuda`, links libtorch with `--no-as-needed` so the
//! CUDA kernels are loaded (tch issues #980 / #907: else `Cuda::is_available()` stays false).
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        if std::env::var_os("CARGO_FEATURE_CUDA").is_some() {
            println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
            println!("cargo:rustc-link-arg=-ltorch");
            println!("cargo:rustc-link-arg=-ltorch_cuda");
        }
    }
}
