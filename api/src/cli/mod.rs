//! Command-line grammar. The surface is stable: scripts and benchmarks rely on it.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

mod compute;

pub use compute::{ReconstructArgs, RenderArgs, UpdateArgs};

#[derive(Debug, Parser)]
#[command(
    name = "twinvault",
    version,
    about = "Versioned, content-addressed digital twins of infrastructure assets"
)]
pub struct Cli {
    /// The store folder.
    #[arg(
        long,
        global = true,
        env = "TWINVAULT_STORE",
        default_value = "./twinvault-data"
    )]
    pub store: PathBuf,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    /// Who is acting, as recorded in the audit chain.
    #[arg(long, global = true, env = "TWINVAULT_ACTOR", default_value = "cli")]
    pub actor: String,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Create an empty store.
    Init,
    /// Run the main job end to end on an embedded store of its own.
    Demo {
        #[arg(long, default_value = "./twinvault-demo")]
        out: PathBuf,
        /// A tiny scene and a few training iterations: seconds, for tests.
        #[arg(long)]
        quick: bool,
    },
    /// Register, list and show assets.
    #[command(subcommand)]
    Asset(AssetCommand),
    /// Bring inspection data in: all or nothing, every file checked first.
    #[command(subcommand)]
    Ingest(IngestCommand),
    /// Write a deterministic synthetic inspection data set with ground truth.
    Synth(SynthArgs),
    /// Train the initial twin on an epoch's images: a new version with field, mesh, metrics.
    Reconstruct(ReconstructArgs),
    /// Follow a new epoch: localize, detect change, re-fit only what changed, fuse the mesh.
    Update(UpdateArgs),
    /// Novel views of a version for given cameras: PNG images, depth as 16-bit PNG (mm).
    Render(RenderArgs),
    /// Versions of an asset, newest first.
    Log(LogArgs),
    /// One version (or the one current at a time).
    Show(ShowArgs),
    /// What changed between two versions.
    Diff(DiffArgs),
    /// Tag a version (permanent) or set a named version (movable); list refs.
    Tag(TagArgs),
    /// A defect track's measurements over epochs.
    Defects(DefectsArgs),
    /// Verify every object, reference, signature and the audit chain.
    Fsck,
    /// Free objects nothing reaches.
    Gc(GcArgs),
    /// Export history tables, a mesh, or what `update` registered per image.
    #[command(subcommand)]
    Export(ExportCommand),
    /// Party keys and version signatures.
    #[command(subcommand)]
    Key(KeyCommand),
    /// Sign a version as a registered party.
    Sign(SignArgs),
    /// Segment defects in a folder of images: one PNG mask per image, 255 = defect.
    Segment(SegmentArgs),
    /// Diagnose an ingested epoch: segment, measure in 3-D, track, rate, report; a new version on main.
    Diagnose(DiagnoseArgs),
    /// Diagnosis reports; `report diagnosis --case FILE.json` rates one measured defect.
    #[command(subcommand)]
    Report(ReportCommand),
    /// Benchmarks; each prints what it measured and its baseline.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Serve the gRPC API (TLS when --tls-cert and --tls-key are given).
    Serve(ServeArgs),
    /// API tokens, each bound to one concession and one role.
    #[command(subcommand)]
    Token(TokenCommand),
    /// Bind assets to the concession whose tokens reach them.
    #[command(subcommand)]
    Concession(ConcessionCommand),
    /// Internal: commit in a loop for the crash test.
    #[command(name = "__crash-child", hide = true)]
    CrashChild {
        #[arg(long)]
        seed: u64,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum AssetKindArg {
    Bridge,
    Tunnel,
    Culvert,
    Other,
}

#[derive(Debug, Subcommand)]
pub enum AssetCommand {
    Create {
        name: String,
        #[arg(long, value_enum)]
        kind: AssetKindArg,
        /// A human-readable title (defaults to NAME).
        #[arg(long)]
        title: Option<String>,
    },
    List,
    Show {
        name: String,
    },
}

#[derive(Debug, Subcommand)]
pub enum IngestCommand {
    /// An inspection epoch: a transforms.json file or folder, or a COLMAP text folder.
    Epoch {
        #[arg(long)]
        asset: String,
        /// The campaign's date, YYYY-MM-DD.
        #[arg(long)]
        date: String,
        path: PathBuf,
    },
    /// Code provisions and expert cases: Markdown with front matter, or JSON Lines.
    Kb { path: PathBuf },
    /// Reference mesh (GLB, glTF, PLY) as a new version on main.
    Mesh(ReferenceArgs),
    /// Reference point cloud (PLY, LAS) as a new version on main.
    Points(ReferenceArgs),
}

#[derive(Debug, Args)]
pub struct ReferenceArgs {
    #[arg(long)]
    pub asset: String,
    /// The survey's date, YYYY-MM-DD: the version's valid time.
    #[arg(long)]
    pub date: String,
    pub file: PathBuf,
}

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// bridge or tunnel.
    #[arg(long, default_value = "bridge")]
    pub scene: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Route views per epoch.
    #[arg(long, default_value_t = 5)]
    pub views: usize,
    /// Close-ups of defects per epoch.
    #[arg(long, default_value_t = 2)]
    pub closeups: usize,
    /// Months of the epochs, comma-separated.
    #[arg(long, default_value = "0,3,6,12", value_delimiter = ',')]
    pub epochs: Vec<u32>,
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    /// Close-ups frame their defect whole at this pixel footprint (mm on the
    /// surface), their size following the defect's; left out, they use the
    /// route camera.
    #[arg(long)]
    pub closeup_footprint_mm: Option<f64>,
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct LogArgs {
    #[arg(long)]
    pub asset: String,
    /// A ref, tag, named version or version id.
    #[arg(long, default_value = "main")]
    pub rev: String,
    #[arg(long, default_value_t = 50)]
    pub limit: usize,
}

#[derive(Debug, Args)]
pub struct ShowArgs {
    #[arg(long)]
    pub asset: String,
    /// A ref, tag, named version or version id (default: main).
    pub rev: Option<String>,
    /// Show the version current at this date or RFC 3339 time instead.
    #[arg(long, conflicts_with = "rev")]
    pub as_of: Option<String>,
}

#[derive(Debug, Args)]
pub struct DiffArgs {
    #[arg(long)]
    pub asset: String,
    pub from: String,
    pub to: String,
}

#[derive(Debug, Args)]
pub struct TagArgs {
    #[arg(long)]
    pub asset: String,
    /// The tag (or, with --named, the version name); omit to list refs.
    pub name: Option<String>,
    #[arg(long, default_value = "main")]
    pub rev: String,
    /// Set a movable named version instead of a permanent tag.
    #[arg(long)]
    pub named: bool,
}

#[derive(Debug, Args)]
pub struct DefectsArgs {
    #[arg(long)]
    pub asset: String,
    #[arg(long)]
    pub track: Option<u64>,
}

#[derive(Debug, Args)]
pub struct GcArgs {
    /// Print what would be freed; change nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Keep unreachable objects younger than this many seconds.
    #[arg(long, default_value_t = 3600)]
    pub grace_secs: u64,
    /// Keep versions that no ref reaches for this many days after their commit.
    #[arg(long, default_value_t = 365)]
    pub keep_days: u64,
}

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// Every history table as Parquet.
    Parquet {
        #[arg(long)]
        out: PathBuf,
    },
    /// A version's mesh as GLB (opens in Blender, MeshLab).
    Mesh {
        #[arg(long)]
        asset: String,
        #[arg(long, default_value = "main")]
        version: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// The refined poses of a version made by `update` as transforms.json, with
    /// the prior and the registration figures per frame; the images in images/ beside it.
    Poses(RegisteredExportArgs),
    /// X̂ per image of a version made by `update`: <image stem>.npy (H×W×3 float32
    /// world coordinates, NaN where the twin shows nothing) and a false-colour .png.
    Coords(RegisteredExportArgs),
    /// The change masks of a version made by `update`: <image stem>.png, 255 = changed.
    Masks(RegisteredExportArgs),
}

/// Which version made by `update` to export, and where to.
#[derive(Debug, Args)]
pub struct RegisteredExportArgs {
    #[arg(long)]
    pub asset: String,
    /// A ref, tag, named version or version id (default: main).
    #[arg(long, conflicts_with = "epoch")]
    pub version: Option<String>,
    /// Instead of --version: the newest update on main that absorbed this epoch (YYYY-MM-DD).
    #[arg(long)]
    pub epoch: Option<String>,
    /// poses: the transforms.json file to write; coords and masks: the folder (created).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Subcommand)]
pub enum KeyCommand {
    /// Generate an ed25519 key for a party, register its public half, write the secret.
    Generate {
        #[arg(long)]
        party: String,
        /// authority | concessionaire | auditor
        #[arg(long)]
        role: String,
        /// Where to write the secret key (hex); must not exist.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct SignArgs {
    #[arg(long)]
    pub asset: String,
    #[arg(long, default_value = "main")]
    pub rev: String,
    #[arg(long)]
    pub party: String,
    /// The party's secret key file (hex), from `key generate`.
    #[arg(long)]
    pub key: PathBuf,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Object writes, commits, history queries, local updates, crash safety.
    Store {
        /// A smaller history and fewer crash rounds, for a quick look.
        #[arg(long)]
        quick: bool,
        /// Scratch folder (default: a temporary one).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Defects observed per epoch (default 10 000; 1 000 with --quick).
        #[arg(long)]
        tracks: Option<u64>,
        /// SIGKILL rounds of the crash test (default 200; 20 with --quick).
        #[arg(long)]
        crash_rounds: Option<usize>,
    },
    /// Localization, change detection and local updates over epochs 0 → 3 → 6 → 12 (seed Tables 2–3).
    Update {
        /// 160×120 images and a quarter of the iterations, for a quick look.
        #[arg(long)]
        quick: bool,
        /// Scratch folder for the synthetic scenes (default: a temporary one).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Scenes, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "bridge,tunnel")]
        scenes: Vec<String>,
        /// Load the epoch-0 twin an earlier run kept under --dir when it was built
        /// from the same images and options (not after a change to the reconstruction code).
        #[arg(long, requires = "dir")]
        reuse_parent: bool,
    },
    /// Table 1 of the seed: reconstruction quality at 2, 3 and 5 views, with ablations.
    Reconstruct {
        /// 160×120 images and a quarter of the iterations, for a quick look.
        #[arg(long)]
        quick: bool,
        /// Scratch folder for the synthetic scenes (default: a temporary one).
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Scenes, comma-separated: bridge, tunnel (synthetic) and lego (the real
        /// Blender scene at its 8 views, PSNR only; `TWINVAULT_LEGO` or ../shared/data/lego).
        #[arg(long, value_delimiter = ',', default_value = "bridge,tunnel")]
        scenes: Vec<String>,
        /// Training view counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "2,3,5")]
        views: Vec<usize>,
        /// Methods, comma-separated: full, no-freq, no-geo, uniform-sampling, colmap
        /// (the peer: COLMAP 3.8 triangulating with the known poses; installed with apt if missing),
        /// and colour-tv (the full method with total variation on the voxel colours).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "full,no-freq,no-geo,uniform-sampling,colmap"
        )]
        methods: Vec<String>,
        /// Multiplies the project's training iterations (on top of --quick's quarter).
        #[arg(long, default_value_t = 1.0)]
        iterations_scale: f64,
    },
    /// Diagnosis: the seed's Table 4 (ROUGE-L, BLEU-4, rating and citation
    /// accuracy of the template, retrieval without geometry and the full chain),
    /// CrackForest cross-validation, measurement and tracks on the synthetic
    /// bridge, and LanceDB retrieval against exact search.
    Diagnose {
        /// Report cases as JSON Lines (default: the project's, compiled in).
        #[arg(long)]
        cases: Option<PathBuf>,
        /// Parts to run, comma-separated: table4, crackforest, synthetic, retrieval.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "table4,crackforest,synthetic,retrieval"
        )]
        parts: Vec<String>,
        /// The synthetic bridge's seed (3, the scene the goals are stated on;
        /// any other is a held-out scene).
        #[arg(long, default_value_t = 3)]
        synthetic_seed: u64,
    },
    /// The gRPC server on loopback under concurrent clients issuing history queries.
    Api {
        /// Measured seconds, after a warm-up of up to 5 s.
        #[arg(long, default_value_t = 60)]
        seconds: u64,
        /// Concurrent clients.
        #[arg(long, default_value_t = 32)]
        clients: usize,
        /// HTTP/2 connections the clients share.
        #[arg(long, default_value_t = 4)]
        connections: usize,
        /// Years of quarterly epochs in the synthetic history.
        #[arg(long, default_value_t = 5)]
        years: usize,
        /// Defects observed per epoch.
        #[arg(long, default_value_t = 500)]
        tracks: u64,
        /// Scratch folder (default: a temporary one).
        #[arg(long)]
        dir: Option<PathBuf>,
    },
    /// The field's render and training step on the GPU against the CPU (rayon);
    /// needs a build with `--features twinvault-api/gpu`.
    Gpu {
        /// Voxels along each edge of the field.
        #[arg(long, default_value_t = 160)]
        size: usize,
        /// Rays per render and per training batch.
        #[arg(long, default_value_t = 65_536)]
        rays: usize,
        /// Timed repetitions of each (the median is reported).
        #[arg(long, default_value_t = 5)]
        reps: usize,
    },
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub addr: std::net::SocketAddr,
    /// PEM certificate chain; with --tls-key the server speaks only TLS.
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of --tls-cert.
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// What answers Knowledge.Search: bm25, lance (MiniLM cosine from the
    /// store's LanceDB table, which `ingest kb` fills) or hybrid (both, fused).
    #[arg(long, value_enum, default_value = "bm25")]
    pub retriever: RetrieverArg,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum RetrieverArg {
    Bm25,
    Lance,
    Hybrid,
}

impl From<RetrieverArg> for crate::knowledge::KnowledgeBackend {
    fn from(arg: RetrieverArg) -> Self {
        match arg {
            RetrieverArg::Bm25 => Self::Bm25,
            RetrieverArg::Lance => Self::Lance,
            RetrieverArg::Hybrid => Self::Hybrid,
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum TokenCommand {
    /// Create a token and print it once; only its hash is stored.
    Create {
        #[arg(long)]
        concession: String,
        /// authority | concessionaire | auditor
        #[arg(long)]
        role: String,
        /// Expiry: a date (valid through that day) or an RFC 3339 time.
        #[arg(long)]
        expires: Option<String>,
    },
    List,
    Revoke {
        id: String,
    },
}

#[derive(Debug, Subcommand)]
pub enum ConcessionCommand {
    /// Put an asset under a concession.
    Assign {
        #[arg(long)]
        asset: String,
        #[arg(long)]
        concession: String,
    },
    /// Store a concession's requirements from JSON (a new id, or an amendment).
    Create {
        /// id, start_date, end_date, currency, daily_availability_charge,
        /// defect_requirements, condition_floors, handback (see the README).
        #[arg(long)]
        file: PathBuf,
    },
    /// Every stored concession.
    List,
}

#[derive(Debug, Args)]
pub struct SegmentArgs {
    /// Folder of images (png, jpg, tiff).
    #[arg(long)]
    pub images: PathBuf,
    /// Folder the masks are written to (created).
    #[arg(long)]
    pub out: PathBuf,
    /// classical | onnx
    #[arg(long, default_value = "classical")]
    pub backend: String,
}

#[derive(Debug, Args)]
pub struct DiagnoseArgs {
    #[arg(long)]
    pub asset: String,
    /// The epoch's date, YYYY-MM-DD.
    #[arg(long)]
    pub epoch: String,
    /// The `twinvault synth` epoch folder whose gt/depth/*.npy give the
    /// pixel→world coordinates (until localization exists).
    #[arg(long)]
    pub ground_truth: Option<PathBuf>,
    /// grounded | chat (default: TWINVAULT_REPORT_BACKEND, else grounded; chat
    /// reads TWINVAULT_CHAT_URL, _MODEL, _TIMEOUT_S, _API_KEY).
    #[arg(long)]
    pub report_backend: Option<String>,
    /// classical | onnx: the segmentation backend the masks come from.
    #[arg(long, default_value = "classical")]
    pub segmenter: String,
    /// What finds the provisions and cases a report cites, among the store's
    /// ingested documents (else the bundled base): bm25, lance (MiniLM cosine
    /// from the store's LanceDB table, which `ingest kb` fills) or hybrid.
    #[arg(long, value_enum, default_value = "bm25")]
    pub retriever: RetrieverArg,
    /// Folder for diagnosis-DATE.md and diagnosis-DATE.html (created).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Subcommand)]
pub enum ReportCommand {
    /// Rate one measured defect given as JSON: condition state, citations, action, deadline.
    Diagnosis {
        /// The case: class, material, element, width_mm, length_mm, depth_mm,
        /// extent_mm, spacing_mm, section_loss.
        #[arg(long)]
        case: PathBuf,
    },
    /// Deadlines, deductions, condition index and handback outlook of an asset
    /// under its concession: report.html, report.json and Parquet tables in --out.
    Compliance {
        #[arg(long)]
        asset: String,
        /// First day of the period, YYYY-MM-DD (default: the concession's start).
        #[arg(long)]
        from: Option<String>,
        /// Last day of the period, YYYY-MM-DD (default: the last epoch).
        #[arg(long)]
        to: Option<String>,
        /// The concession (default: the one the asset is assigned to).
        #[arg(long)]
        concession: Option<String>,
        #[arg(long)]
        out: PathBuf,
    },
}
