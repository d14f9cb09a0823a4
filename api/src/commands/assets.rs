//! `twinvault asset create|list|show`.

use serde::Serialize;
use twinvault_schema::record::{Asset, AssetKind};
use twinvault_schema::time::format_unix;
use twinvault_store::Store;

use crate::cli::{AssetCommand, AssetKindArg};
use crate::output::Output;

#[derive(Serialize)]
struct AssetView {
    slug: String,
    id: String,
    kind: String,
    name: String,
    created_at: String,
    components: usize,
    epochs: Vec<String>,
    refs: Vec<twinvault_store::RefEntry>,
}

fn view(store: &Store, asset: &Asset) -> anyhow::Result<AssetView> {
    Ok(AssetView {
        slug: asset.slug.clone(),
        id: hex::encode(&asset.id),
        kind: twinvault_schema::labels::asset_kind(asset.kind),
        name: asset.name.clone(),
        created_at: format_unix(asset.created_at),
        components: asset.components.len(),
        epochs: store
            .epochs(&asset.slug)?
            .into_iter()
            .map(|(d, _)| d)
            .collect(),
        refs: store.refs(&asset.slug)?,
    })
}

pub(crate) fn run(
    store: &Store,
    cmd: &AssetCommand,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    match cmd {
        AssetCommand::Create { name, kind, title } => {
            let kind = match kind {
                AssetKindArg::Bridge => AssetKind::Bridge,
                AssetKindArg::Tunnel => AssetKind::Tunnel,
                AssetKindArg::Culvert => AssetKind::Culvert,
                AssetKindArg::Other => AssetKind::Other,
            };
            let asset = store.create_asset(name, kind, title.as_deref().unwrap_or(name), actor)?;
            out.emit(&view(store, &asset)?, |a| {
                format!("created {} {} ({})", a.kind, a.slug, a.id)
            })
        }
        AssetCommand::List => {
            let views = store
                .assets()?
                .iter()
                .map(|a| view(store, a))
                .collect::<anyhow::Result<Vec<_>>>()?;
            out.emit(&views, |views| {
                views
                    .iter()
                    .map(|a| {
                        format!(
                            "{:<24} {:<8} {} epochs  {}",
                            a.slug,
                            a.kind,
                            a.epochs.len(),
                            a.name
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            })
        }
        AssetCommand::Show { name } => {
            let asset = store.asset(name)?;
            out.emit(&view(store, &asset)?, |a| {
                let mut text = format!(
                    "asset {}\nid       {}\nkind     {}\nname     {}\ncreated  {}\nepochs   {}\n",
                    a.slug,
                    a.id,
                    a.kind,
                    a.name,
                    a.created_at,
                    a.epochs.join(", ")
                );
                for r in &a.refs {
                    text.push_str(&format!(
                        "{}/{} -> {}\n",
                        r.kind.prefix(),
                        r.name,
                        &r.target[..12]
                    ));
                }
                text
            })
        }
    }
}
