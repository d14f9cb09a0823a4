//! Compiles `protos/` into prost messages and tonic services, and writes the
//! descriptor set that the field-number lock test and gRPC reflection read.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A system protoc wins (lance's build scripts need one anyway); otherwise the
    // vendored binary, so a fresh machine needs no manual step.
    if std::env::var_os("PROTOC").is_none() && which_protoc().is_none() {
        let protoc = protoc_bin_vendored::protoc_bin_path()?;
        unsafe_set_protoc(protoc);
    }
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let protos = [
        "protos/twinvault/record/v1/records.proto",
        "protos/twinvault/api/v1/api.proto",
    ];
    tonic_prost_build::configure()
        .btree_map(".")
        .file_descriptor_set_path(out.join("twinvault_descriptor.bin"))
        .compile_protos(&protos, &["protos"])?;
    for proto in protos {
        println!("cargo:rerun-if-changed={proto}");
    }
    Ok(())
}

fn which_protoc() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("protoc"))
        .find(|candidate| candidate.is_file())
}

#[allow(unsafe_code)]
fn unsafe_set_protoc(protoc: PathBuf) {
    // SAFETY: build scripts run single-threaded; nothing else reads the environment.
    unsafe { std::env::set_var("PROTOC", protoc) };
}
