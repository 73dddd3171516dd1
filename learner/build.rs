// Embeds libtorch's library directory as an rpath so that test binaries, examples and the
// benchmark find `libtorch*.so` at run time without `LD_LIBRARY_PATH`.
//
// `LIBTORCH` is set by `.cargo/config.toml` (an absolute path to `.libtorch`, the symlink that
// `scripts/setup.sh` points at the PyPI torch wheel). torch-sys links against the same folder.
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let Ok(libtorch) = std::env::var("LIBTORCH") else {
        println!(
            "cargo:warning=LIBTORCH is not set; binaries will need LD_LIBRARY_PATH to find libtorch \
             (run scripts/setup.sh and build from the workspace so .cargo/config.toml applies)"
        );
        return;
    };
    let mut dir = PathBuf::from(libtorch);
    if dir.is_relative() {
        // The workspace root is the parent of this crate's manifest directory.
        let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
        dir = manifest.parent().unwrap().join(dir);
    }
    let lib = dir.join("lib");
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    // torch-sys links libtorch_cuda, but nothing references its symbols directly, so the
    // linker's --as-needed drops it and `tch::Cuda::is_available()` reports false even on a GPU
    // machine. Keep it when the libtorch build has CUDA.
    if lib.join("libtorch_cuda.so").exists() {
        println!("cargo:rustc-link-arg=-L{}", lib.display());
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
