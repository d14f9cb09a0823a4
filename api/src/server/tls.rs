//! TLS for the server: rustls (ring) with a PEM certificate chain and key.

use std::path::Path;

use anyhow::Context;
use tonic::transport::{Identity, ServerTlsConfig};

/// Reads a PEM certificate chain and private key into the server's identity.
pub fn identity_from_files(cert: &Path, key: &Path) -> anyhow::Result<Identity> {
    let cert = std::fs::read(cert).with_context(|| format!("--tls-cert {}", cert.display()))?;
    let key = std::fs::read(key).with_context(|| format!("--tls-key {}", key.display()))?;
    Ok(Identity::from_pem(cert, key))
}

/// The server's TLS configuration for `identity`.
pub fn server_config(identity: Identity) -> ServerTlsConfig {
    // rustls picks its crypto provider from the process; name ring once, since a
    // build that also links aws-lc (the s3 feature) would otherwise have two.
    // ring is deprecated only for lacking post-quantum key exchange; aws-lc would
    // add a C/cmake build to every machine for it.
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    let _ = provider.install_default();
    ServerTlsConfig::new().identity(identity)
}
