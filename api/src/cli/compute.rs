//! Arguments of the commands that run compute jobs: reconstruct, update, render.

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
pub struct ReconstructArgs {
    #[arg(long)]
    pub asset: String,
    /// The epoch's date, YYYY-MM-DD.
    #[arg(long)]
    pub epoch: String,
    /// Train on this many frames, spread evenly over the epoch (default: all).
    #[arg(long)]
    pub views: Option<usize>,
    /// Histogram equalisation instead of frequency enhancement.
    #[arg(long)]
    pub no_freq: bool,
    /// No plane and line priors.
    #[arg(long)]
    pub no_geo: bool,
    /// Every pixel equally likely as a ray, instead of saliency sampling.
    #[arg(long)]
    pub uniform_sampling: bool,
    /// The box to reconstruct, metres: x0,y0,z0,x1,y1,z1 (default: the reference geometry's).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub bounds: Option<Vec<f64>>,
    /// Seed of ray sampling.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Multiplies the training iterations of both stages (quick runs: 0.05).
    #[arg(long, default_value_t = 1.0)]
    pub iterations_scale: f64,
    /// Rays per training batch (default: the training config's).
    #[arg(long)]
    pub rays_per_batch: Option<usize>,
    /// Total variation on the voxel colours, against coloured floaters in
    /// sparse views (0: off; 0.3 lifts the real lego's validation PSNR by
    /// 1.3 dB but costs the synthetic tunnel's textured lining 3 dB).
    #[arg(long, default_value_t = 0.0)]
    pub colour_tv: f32,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[arg(long)]
    pub asset: String,
    /// A ref, tag, named version or version id.
    #[arg(long, default_value = "main")]
    pub version: String,
    /// The cameras: a transforms.json file (or the folder holding one).
    #[arg(long)]
    pub cameras: PathBuf,
    /// One PNG per frame, named after its image; depth in DIR/depth/.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct UpdateArgs {
    #[arg(long)]
    pub asset: String,
    /// The new epoch's date, YYYY-MM-DD.
    #[arg(long)]
    pub epoch: String,
    /// Use this many frames, spread evenly over the epoch (default: all).
    #[arg(long)]
    pub views: Option<usize>,
    /// κ of the adaptive threshold (seed equation 16).
    #[arg(long, default_value_t = 2.5)]
    pub kappa: f32,
    /// Seed of the local fit's ray sampling.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Multiplies the local fit's iterations (quick runs: 0.1).
    #[arg(long, default_value_t = 1.0)]
    pub iterations_scale: f64,
}
