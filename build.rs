//! Compiles the recording schemas in proto/ with protox (pure Rust, no `protoc` binary) and
//! generates their Rust types with prost-build.
//!
//! Two descriptor sets come out of the same sources: one with source info, so that the proto
//! comments become the generated types' doc comments, and one without, written to
//! `OUT_DIR/polypack_descriptors.bin` and embedded by `record::file_descriptor_set()`: it is every
//! MCAP channel's schema (protobuf profile). It keeps `include_imports(true)` so that readers in
//! other languages find every imported file in the set.

use std::error::Error;
use std::path::PathBuf;

const ROOT: &str = "polypack/v1/recording.proto";

fn main() -> Result<(), Box<dyn Error>> {
    println!("cargo:rerun-if-changed=proto");
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);

    let schema = protox::Compiler::new(["proto"])?
        .include_imports(true)
        .include_source_info(false)
        .open_file(ROOT)?
        .encode_file_descriptor_set();
    std::fs::write(out_dir.join("polypack_descriptors.bin"), schema)?;

    let documented = protox::Compiler::new(["proto"])?
        .include_imports(true)
        .include_source_info(true)
        .open_file(ROOT)?
        .file_descriptor_set();
    prost_build::Config::new()
        // `impl prost::Name`: the reader checks a channel's schema name against the type asked for.
        .enable_type_names()
        .compile_fds(documented)?;
    Ok(())
}
