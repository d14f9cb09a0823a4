//! TLS on loopback: a self-signed certificate from rcgen, a real rustls handshake
//! with a client that trusts it, and a plaintext client that cannot get through.

mod server_support;

use server_support::{OWN, authed, fixture};
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Identity};
use twinvault_schema::api::GetAssetRequest;
use twinvault_schema::api::assets_client::AssetsClient;
use twinvault_store::Role;

#[tokio::test]
async fn tls_handshake_works_and_plaintext_is_refused() {
    let cert = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    let (cert_pem, key_pem) = (cert.cert.pem(), cert.signing_key.serialize_pem());
    // The server reads the files `twinvault serve --tls-cert --tls-key` would.
    let dir = tempfile::tempdir().unwrap();
    let (cert_file, key_file) = (dir.path().join("cert.pem"), dir.path().join("key.pem"));
    std::fs::write(&cert_file, &cert_pem).unwrap();
    std::fs::write(&key_file, &key_pem).unwrap();
    let identity: Identity =
        twinvault_api::server::tls::identity_from_files(&cert_file, &key_file).unwrap();
    let f = fixture(Some(identity)).await;
    let port = f.running.addr.port();
    let token = f.token(OWN, Role::Auditor);
    let get = || {
        authed(
            GetAssetRequest {
                slug: "bridge-n".into(),
            },
            token,
        )
    };

    let tls = ClientTlsConfig::new()
        .ca_certificate(Certificate::from_pem(&cert_pem))
        .domain_name("localhost");
    let channel = Channel::from_shared(format!("https://127.0.0.1:{port}"))
        .unwrap()
        .tls_config(tls)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let asset = AssetsClient::new(channel)
        .get_asset(get())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(asset.slug, "bridge-n");

    // Plaintext HTTP/2 against the TLS port: the handshake or the call fails.
    let plain = Channel::from_shared(format!("http://127.0.0.1:{port}"))
        .unwrap()
        .connect()
        .await;
    if let Ok(channel) = plain {
        let refused = AssetsClient::new(channel).get_asset(get()).await;
        assert!(refused.is_err(), "plaintext call went through: {refused:?}");
    }

    // A client that does not trust the certificate fails the handshake.
    let untrusting = Channel::from_shared(format!("https://127.0.0.1:{port}"))
        .unwrap()
        .tls_config(ClientTlsConfig::new().domain_name("localhost"))
        .unwrap()
        .connect()
        .await;
    if let Ok(channel) = untrusting {
        assert!(AssetsClient::new(channel).get_asset(get()).await.is_err());
    }
}
