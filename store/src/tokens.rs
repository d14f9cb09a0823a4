//! API tokens: bound to one concession and one role, stored only as a BLAKE3 hash
//! of their secret, with an expiry; created, checked and revoked here, every change
//! entered in the audit chain.

use rand::RngCore;
use sled::Transactional;
use twinvault_schema::record::Asset;

use crate::audit::{AuditNote, append_audit};
use crate::store::now;
use crate::{Result, Store, StoreError};

const PREFIX: &str = "tvk";

/// What a token may do; see `twinvault-api`'s server for the matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The public authority: reads everything of its concession and approves.
    Authority,
    /// The operator: writes epochs, runs jobs, reads.
    Concessionaire,
    /// Reads only.
    Auditor,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Authority => "authority",
            Role::Concessionaire => "concessionaire",
            Role::Auditor => "auditor",
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Role {
    type Err = StoreError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "authority" => Ok(Role::Authority),
            "concessionaire" => Ok(Role::Concessionaire),
            "auditor" => Ok(Role::Auditor),
            other => Err(StoreError::invalid(
                "role",
                format!("{other:?}: expected authority, concessionaire or auditor"),
            )),
        }
    }
}

/// A token as the store knows it: everything but its secret.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TokenInfo {
    pub id: String,
    pub concession: String,
    pub role: Role,
    pub created_at: i64,
    /// Seconds since the Unix epoch, UTC; 0 = never.
    pub expires_at: i64,
    /// 0 while the token is live.
    pub revoked_at: i64,
    pub created_by: String,
}

impl TokenInfo {
    /// The caller's identity as the audit chain records it.
    pub fn actor(&self) -> String {
        format!("token:{}/{}", self.id, self.role)
    }
}

#[derive(serde::Serialize, serde::Deserialize)]
struct StoredToken {
    #[serde(flatten)]
    info: TokenInfo,
    /// BLAKE3 of the secret part, hex: a leaked index does not leak tokens.
    secret_hash: String,
}

/// The answer to "may this bearer token act?".
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenCheck {
    Valid(TokenInfo),
    Unknown,
    Expired(TokenInfo),
    Revoked(TokenInfo),
}

fn check_concession(id: &str) -> Result<()> {
    if id.is_empty() || id.len() > 128 || id.contains(char::is_whitespace) {
        return Err(StoreError::invalid(
            "concession",
            format!("{id:?}: use 1-128 characters without spaces"),
        ));
    }
    Ok(())
}

fn decode(bytes: &[u8]) -> Result<StoredToken> {
    serde_json::from_slice(bytes).map_err(|e| StoreError::invalid("token record", e.to_string()))
}

impl Store {
    /// Creates a token for `concession` and `role`, valid until `expires_at` (or
    /// forever); returns it and its secret, which is shown once and never stored.
    pub fn create_token(
        &self,
        concession: &str,
        role: Role,
        expires_at: Option<i64>,
        actor: &str,
    ) -> Result<(TokenInfo, String)> {
        check_concession(concession)?;
        let created_at = now();
        if let Some(t) = expires_at
            && t <= created_at
        {
            return Err(StoreError::invalid("expires", "lies in the past"));
        }
        let mut rng = rand::thread_rng();
        let (mut id, mut secret) = ([0u8; 8], [0u8; 32]);
        rng.fill_bytes(&mut id);
        rng.fill_bytes(&mut secret);
        let (id, secret) = (hex::encode(id), hex::encode(secret));
        let info = TokenInfo {
            id: id.clone(),
            concession: concession.to_string(),
            role,
            created_at,
            expires_at: expires_at.unwrap_or(0),
            revoked_at: 0,
            created_by: actor.to_string(),
        };
        let stored = StoredToken {
            info: info.clone(),
            secret_hash: blake3::hash(secret.as_bytes()).to_hex().to_string(),
        };
        let bytes = serde_json::to_vec(&stored)
            .map_err(|e| StoreError::invalid("token record", e.to_string()))?;
        let detail = format!("{concession}/{role}");
        let t = &self.trees;
        [t.tokens.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
            tx[0].insert(id.as_bytes(), bytes.as_slice())?;
            append_audit(
                &tx[1],
                &tx[2],
                AuditNote::new(actor, "token.create", &id, &detail),
            )?;
            Ok(())
        })?;
        self.flush()?;
        Ok((info, format!("{PREFIX}_{id}_{secret}")))
    }

    /// Checks a bearer token at time `at` (seconds, UTC).
    pub fn check_token(&self, token: &str, at: i64) -> Result<TokenCheck> {
        let mut parts = token.trim().splitn(3, '_');
        let (Some(PREFIX), Some(id), Some(secret)) = (parts.next(), parts.next(), parts.next())
        else {
            return Ok(TokenCheck::Unknown);
        };
        let Some(bytes) = self.trees.tokens.get(id.as_bytes())? else {
            return Ok(TokenCheck::Unknown);
        };
        let stored = decode(&bytes)?;
        let expected = blake3::Hash::from_hex(&stored.secret_hash)
            .map_err(|e| StoreError::invalid("token record", e.to_string()))?;
        // blake3::Hash compares in constant time.
        if blake3::hash(secret.as_bytes()) != expected {
            return Ok(TokenCheck::Unknown);
        }
        let info = stored.info;
        Ok(if info.revoked_at != 0 {
            TokenCheck::Revoked(info)
        } else if info.expires_at != 0 && info.expires_at <= at {
            TokenCheck::Expired(info)
        } else {
            TokenCheck::Valid(info)
        })
    }

    /// Revokes token `id`; revoking twice keeps the first time.
    pub fn revoke_token(&self, id: &str, actor: &str) -> Result<TokenInfo> {
        let bytes = self
            .trees
            .tokens
            .get(id.as_bytes())?
            .ok_or_else(|| StoreError::invalid("token", format!("{id:?} does not exist")))?;
        let mut stored = decode(&bytes)?;
        if stored.info.revoked_at == 0 {
            stored.info.revoked_at = now();
            let bytes = serde_json::to_vec(&stored)
                .map_err(|e| StoreError::invalid("token record", e.to_string()))?;
            let t = &self.trees;
            [t.tokens.clone(), t.meta.clone(), t.audit.clone()].transaction(|tx| {
                tx[0].insert(id.as_bytes(), bytes.as_slice())?;
                append_audit(
                    &tx[1],
                    &tx[2],
                    AuditNote::new(actor, "token.revoke", id, ""),
                )?;
                Ok(())
            })?;
            self.flush()?;
        }
        Ok(stored.info)
    }

    /// Every token, by id.
    pub fn tokens(&self) -> Result<Vec<TokenInfo>> {
        self.trees
            .tokens
            .iter()
            .map(|kv| Ok(decode(&kv?.1)?.info))
            .collect()
    }

    /// Puts asset `slug` under concession `concession`: what its tokens reach.
    pub fn set_asset_concession(&self, slug: &str, concession: &str, actor: &str) -> Result<Asset> {
        check_concession(concession)?;
        let mut asset = self.asset(slug)?;
        asset.concession_id = concession.to_string();
        self.update_asset(&asset, actor)?;
        Ok(asset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinvault_schema::record::AssetKind;

    #[test]
    fn tokens_verify_expire_revoke_and_are_stored_hashed() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::init(dir.path()).unwrap();
        let (info, secret) = store
            .create_token("c-1", Role::Auditor, None, "admin")
            .unwrap();
        assert_eq!(
            store.check_token(&secret, now()).unwrap(),
            TokenCheck::Valid(info.clone())
        );
        let raw = store.trees.tokens.get(info.id.as_bytes()).unwrap().unwrap();
        let secret_part = secret.rsplit('_').next().unwrap();
        assert!(!String::from_utf8_lossy(&raw).contains(secret_part));
        let swap = if secret.ends_with('0') { '1' } else { '0' };
        let forged = format!("{}{swap}", &secret[..secret.len() - 1]);
        assert_eq!(
            store.check_token(&forged, now()).unwrap(),
            TokenCheck::Unknown
        );
        assert_eq!(
            store.check_token("junk", now()).unwrap(),
            TokenCheck::Unknown
        );

        let (short, s2) = store
            .create_token("c-1", Role::Authority, Some(now() + 100), "admin")
            .unwrap();
        assert!(
            matches!(store.check_token(&s2, now() + 200).unwrap(), TokenCheck::Expired(i) if i.id == short.id)
        );
        store.revoke_token(&info.id, "admin").unwrap();
        assert!(matches!(
            store.check_token(&secret, now()).unwrap(),
            TokenCheck::Revoked(_)
        ));
        assert!(store.create_token("c 1", Role::Auditor, None, "a").is_err());
        assert!(
            store
                .create_token("c", Role::Auditor, Some(1), "a")
                .is_err()
        );
        assert_eq!(store.tokens().unwrap().len(), 2);

        store
            .create_asset("b", AssetKind::Bridge, "B", "admin")
            .unwrap();
        store.set_asset_concession("b", "c-1", "admin").unwrap();
        assert_eq!(store.asset("b").unwrap().concession_id, "c-1");
        let actions: Vec<String> = store
            .audit_entries(0, 100)
            .unwrap()
            .into_iter()
            .map(|(e, _)| e.action)
            .collect();
        assert_eq!(actions.iter().filter(|a| *a == "token.create").count(), 2);
        assert!(actions.contains(&"token.revoke".to_string()));
        assert_eq!(store.verify_audit_chain().unwrap(), actions.len() as u64);
    }
}
