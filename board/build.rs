//! Puts memory.x where cortex-m-rt's link.x finds it, and links with link.x. The link argument
//! lives here rather than in .cargo/config.toml because cargo reads that file only when it is
//! run from this folder, not with `--manifest-path board/Cargo.toml` from the repository root.
//!
//! Also picks the folder of the assets the image carries (`model.tdm`, `recording.f32`): the
//! environment variable `TANDEM_BOARD_ASSETS` if set (a path, relative ones to this folder),
//! else `assets/`. `src/main.rs` reads it as `TANDEM_BOARD_ASSETS_DIR`.

use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    // cortex-m-rt's linker script (it includes memory.x). No defmt transport in this image, so
    // no -Tdefmt.x.
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");

    let here = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let assets = env::var_os("TANDEM_BOARD_ASSETS")
        .filter(|dir| !dir.is_empty())
        .map_or_else(|| here.join("assets"), |dir| here.join(dir));
    // A plain message and exit status 1, not a panic's backtrace: cargo prints it as the
    // build's error.
    for file in ["model.tdm", "recording.f32"] {
        let path = assets.join(file);
        if !path.is_file() {
            eprintln!(
                "error: {} is not a file: the image carries the model.tdm and recording.f32 of \
                 the folder TANDEM_BOARD_ASSETS names (board/assets when unset); make_assets \
                 writes both",
                path.display()
            );
            std::process::exit(1);
        }
    }
    let Some(assets) = assets.to_str() else {
        eprintln!("error: TANDEM_BOARD_ASSETS must be a UTF-8 path");
        std::process::exit(1);
    };
    println!("cargo:rustc-env=TANDEM_BOARD_ASSETS_DIR={assets}");
    println!("cargo:rerun-if-env-changed=TANDEM_BOARD_ASSETS");
}
