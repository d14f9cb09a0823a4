//! The real-data row of the table: Blender's `lego` in the 8-view protocol of
//! DietNeRF and FreeNeRF — trained on the 8 training views, PSNR on the
//! validation views (the data set has no true surface to score geometry on).

use std::path::{Path, PathBuf};

use anyhow::Context;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::freq::ImageF32;
use twinvault_compute::inputs::{camera, decode_rgb};
use twinvault_compute::reconstruct::InputView;

use super::{Method, Row, Table, train_cell};

/// The scene fits a cube of side about 3 around the origin (the data set's README).
const HALF_SIDE: f64 = 1.5;

/// The field's lengths (voxel sizes, margins, near planes) are tuned in
/// metres on 20-odd-metre structures; the scene is scaled up to that size so
/// they apply unchanged. PSNR does not depend on the scale.
pub const WORLD_SCALE: f64 = 6.0;

/// The images are composited on white, as the sparse-view protocol trains
/// them (FreeNeRF, RegNeRF): the field's background starts there.
pub const BACKGROUND: [f32; 3] = [0.99, 0.99, 0.99];

/// `TWINVAULT_LEGO`, else the data set beside the repository.
pub fn data_dir() -> PathBuf {
    std::env::var_os("TWINVAULT_LEGO").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/lego"),
        PathBuf::from,
    )
}

/// The training and validation views, scaled by [`WORLD_SCALE`], and the box.
#[derive(Debug)]
pub struct LegoScene {
    pub train: Vec<InputView>,
    pub validation: Vec<InputView>,
    pub roi: [[f64; 3]; 2],
}

/// Reads `dir`'s `transforms_train.json` and `transforms_val.json`; `halve`
/// averages 2×2 pixels (the quick run).
pub fn load(dir: &Path, halve: bool) -> anyhow::Result<LegoScene> {
    let split = |name: &str| read_views(&dir.join(name), halve);
    let s = HALF_SIDE * WORLD_SCALE;
    Ok(LegoScene {
        train: split("transforms_train.json")?,
        validation: split("transforms_val.json")?,
        roi: [[-s; 3], [s; 3]],
    })
}

fn read_views(path: &Path, halve: bool) -> anyhow::Result<Vec<InputView>> {
    let set = twinvault_ingest::cameras::transforms::read(path)
        .with_context(|| format!("the lego data set (set TWINVAULT_LEGO): {}", path.display()))?;
    set.frames
        .into_iter()
        .map(|mut f| {
            let bytes = std::fs::read(&f.image_path)
                .with_context(|| format!("reading {}", f.image_path.display()))?;
            let image = decode_rgb(&bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", f.image_path.display()))?;
            f.complete(image.width as u32, image.height as u32)?;
            let mut c2w = f.pose;
            for row in c2w.iter_mut().take(3) {
                row[3] *= WORLD_SCALE;
            }
            let cam =
                camera(&f.intrinsics, &c2w).map_err(|e| anyhow::anyhow!("{}: {e}", f.field))?;
            Ok(if halve {
                InputView {
                    camera: halve_camera(&cam),
                    image: halve_image(&image),
                }
            } else {
                InputView { camera: cam, image }
            })
        })
        .collect()
}

/// The camera of an image shrunk 2× (odd last rows and columns dropped).
fn halve_camera(c: &PinholeCamera) -> PinholeCamera {
    PinholeCamera {
        fx: c.fx / 2.0,
        fy: c.fy / 2.0,
        cx: c.cx / 2.0,
        cy: c.cy / 2.0,
        width: c.width / 2,
        height: c.height / 2,
        c2w: c.c2w,
    }
}

/// Each output pixel the mean of a 2×2 block.
fn halve_image(img: &ImageF32) -> ImageF32 {
    let (w, h) = (img.width / 2, img.height / 2);
    let mut out = ImageF32::filled(w, h, img.channels, 0.0);
    for y in 0..h {
        for x in 0..w {
            for c in 0..img.channels {
                let sum: f32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|(dx, dy)| img.data[img.index(2 * x + dx, 2 * y + dy, c)])
                    .sum();
                let i = out.index(x, y, c);
                out.data[i] = sum / 4.0;
            }
        }
    }
    out
}

/// Trains one method on lego's 8 training views; PSNR on its validation
/// views, and no geometry (the data set has no true surface).
pub(super) fn measure(
    data: &LegoScene,
    method: Method,
    table: &Table,
    artefacts: &Path,
) -> anyhow::Result<Row> {
    let validation: Vec<&InputView> = data.validation.iter().collect();
    let scene = (data.roi, Some(BACKGROUND));
    let cell = train_cell(&data.train, &validation, scene, method, table, artefacts)?;
    Ok(Row {
        scene: "lego",
        method,
        views: data.train.len(),
        chamfer_m: f64::NAN,
        f1_10cm: f64::NAN,
        f1_5cm: f64::NAN,
        precision_10cm: f64::NAN,
        recall_10cm: f64::NAN,
        observed_by_one_training_view: f64::NAN,
        observed_by_two_training_views: f64::NAN,
        scored_points: 0,
        psnr_db: cell.psnr_db,
        depth_rel_error: f64::NAN,
        stereo_matches: cell.recon.stereo_depths.iter().map(Vec::len).sum(),
        stereo_rel_error: f64::NAN,
        seconds: cell.seconds,
        peak_mb: cell.peak_mb,
        mesh_triangles: cell.recon.mesh.triangles.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halving_keeps_the_mean_and_the_field_of_view() {
        let img = ImageF32::from_fn_grey(4, 2, |x, y| (x + 4 * y) as f32);
        let half = halve_image(&img);
        assert_eq!((half.width, half.height), (2, 1));
        assert_eq!(half.data, vec![2.5, 4.5]);
        let cam = PinholeCamera {
            fx: 100.0,
            fy: 100.0,
            cx: 2.0,
            cy: 1.0,
            width: 4,
            height: 2,
            c2w: [
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        };
        // The ray through the image's middle is the same before and after.
        let (a, b) = (cam.ray_at(2.0, 1.0), halve_camera(&cam).ray_at(1.0, 0.5));
        assert_eq!(a, b);
    }

    #[test]
    fn the_data_set_beside_the_repository_loads_scaled() {
        let dir = data_dir();
        if !dir.exists() {
            eprintln!("skipped: {} is absent", dir.display());
            return;
        }
        let lego = load(&dir, true).unwrap();
        assert_eq!((lego.train.len(), lego.validation.len()), (8, 8));
        let v = &lego.train[0];
        assert_eq!((v.image.width, v.image.height), (200, 200));
        // Blender's cameras sit about 4 units from the origin, scaled here.
        let r = v.camera.centre().iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!((3.0 * WORLD_SCALE..5.5 * WORLD_SCALE).contains(&r), "{r}");
    }
}
