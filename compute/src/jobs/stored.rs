//! A trained field in the store and back: the grid as bricks, and in the
//! tree's field config the background map, the density shift and the render
//! settings, so a stored version renders exactly as it was trained.

use twinvault_schema::ObjectId;
use twinvault_schema::record::{Brick, FieldConfig, FieldTree, Parameter};
use twinvault_store::Objects;
use twinvault_store::bricks::{read_grid, write_grid};

use crate::field::{BG_CHANNELS, Background, CHANNELS, RenderSettings, TrainedField, VoxelField};
use crate::{ComputeError, Result};

/// Brick edges, voxels, a reconstruction chooses from, largest first.
pub const BRICK_SIZES: [usize; 3] = [16, 8, 4];

/// Fewest bricks a reconstruction's field is cut into where a brick edge
/// allows: a local update rewrites whole bricks, so a field of a few hundred
/// has a 5 % change touch twice that share of them (the synthetic tunnel, 300
/// bricks of 8³: 10 %).
pub const MIN_BRICKS: usize = 1000;

/// The brick edge, voxels, a reconstruction stores a field of `dims` voxels
/// in (updates keep their parent's): the largest of [`BRICK_SIZES`] that cuts
/// it into [`MIN_BRICKS`] or more, else the smallest.
pub fn brick_size_for(dims: [usize; 3]) -> usize {
    let bricks = |edge: usize| dims.iter().map(|d| d.div_ceil(edge)).product::<usize>();
    let smallest = BRICK_SIZES[BRICK_SIZES.len() - 1];
    BRICK_SIZES
        .into_iter()
        .find(|&edge| bricks(edge) >= MIN_BRICKS)
        .unwrap_or(smallest)
}

/// What the field tree's `channel_layout` says of a radiance field.
pub const CHANNEL_LAYOUT: &str = "raw_density,raw_r,raw_g,raw_b,raw_aux";

const STEP: &str = "render.step";
const NEAR: &str = "render.near";
const MIN_TRANSMITTANCE: &str = "render.min_transmittance";

fn background_brick(bg: &Background) -> Brick {
    Brick {
        origin: vec![0, 0, 0],
        extent: vec![bg.width as u32, bg.height as u32, 1],
        channels: BG_CHANNELS as u32,
        values_f32_le: bg.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

/// Writes `trained`'s field as bricks of `brick_size`³ voxels and a tree;
/// returns the tree's id.
pub fn write_field(
    objects: &Objects,
    trained: &TrainedField,
    brick_size: usize,
) -> Result<ObjectId> {
    let s = &trained.settings;
    // f32 `Display` is the shortest text that reads back to the same bits.
    let parameters = [
        (MIN_TRANSMITTANCE, s.min_transmittance),
        (NEAR, s.near),
        (STEP, s.step),
    ]
    .map(|(name, value)| Parameter {
        name: name.into(),
        value: value.to_string(),
    })
    .to_vec();
    let config = FieldConfig {
        channel_layout: CHANNEL_LAYOUT.into(),
        parameters,
        background: Some(background_brick(&trained.background)),
        density_shift: trained.field.density_shift,
        ..Default::default()
    };
    let (id, _) = write_grid(objects, &trained.field.grid, brick_size, config)?;
    Ok(id)
}

/// The brick edge, in voxels, of the stored field tree `tree_id`.
pub fn stored_brick_size(objects: &Objects, tree_id: &ObjectId) -> Result<usize> {
    let tree: FieldTree = objects.get_record(tree_id)?;
    match tree.brick_size {
        0 => Err(ComputeError::invalid(
            format!("field tree {} brick_size", tree_id.short()),
            "is 0",
        )),
        b => Ok(b as usize),
    }
}

/// A stored radiance field, ready to render (training statistics are zero).
pub fn read_field(objects: &Objects, tree_id: &ObjectId) -> Result<TrainedField> {
    let what = |field: &str| format!("field tree {} {field}", tree_id.short());
    let tree: FieldTree = objects.get_record(tree_id)?;
    let config = tree.config.unwrap_or_default();
    if config.channel_layout != CHANNEL_LAYOUT || config.channels as usize != CHANNELS {
        return Err(ComputeError::invalid(
            what("config"),
            format!(
                "{} channels laid out {:?}: not a radiance field ({CHANNEL_LAYOUT})",
                config.channels, config.channel_layout
            ),
        ));
    }
    let bg = config
        .background
        .as_ref()
        .ok_or_else(|| ComputeError::invalid(what("config.background"), "is unset"))?;
    let background =
        read_background(bg).map_err(|r| ComputeError::invalid(what("config.background"), r))?;
    let param = |name: &str| -> Result<f32> {
        let p = config.parameters.iter().find(|p| p.name == name);
        p.and_then(|p| p.value.parse::<f32>().ok())
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                ComputeError::invalid(
                    what("config.parameters"),
                    format!("{name} is missing or not a number"),
                )
            })
    };
    let settings = RenderSettings {
        step: param(STEP)?,
        near: param(NEAR)?,
        min_transmittance: param(MIN_TRANSMITTANCE)?,
    };
    let grid = read_grid(objects, tree_id)?;
    Ok(TrainedField {
        field: VoxelField {
            grid,
            density_shift: config.density_shift,
        },
        background,
        settings,
        final_mse: 0.0,
        plane_points: 0,
        line_points: 0,
        occupied_fraction: 0.0,
    })
}

fn read_background(b: &Brick) -> std::result::Result<Background, String> {
    let [w, h, d] = <[u32; 3]>::try_from(b.extent.as_slice())
        .map_err(|_| format!("extent has {} entries, not 3", b.extent.len()))?
        .map(|v| v as usize);
    let n = w * h * BG_CHANNELS;
    if d != 1
        || w == 0
        || h == 0
        || b.channels as usize != BG_CHANNELS
        || b.values_f32_le.len() != 4 * n
    {
        return Err(format!(
            "extent {:?} with {} channels and {} value bytes is not a {BG_CHANNELS}-channel map",
            b.extent,
            b.channels,
            b.values_f32_le.len()
        ));
    }
    let data = b
        .values_f32_le
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(Background {
        width: w,
        height: h,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_brick_edge_is_the_largest_that_cuts_a_thousand_bricks() {
        // 153×107×53 voxels (the bridge): 280 of 16³, 1960 of 8³.
        assert_eq!(brick_size_for([153, 107, 53]), 8);
        // 150 of 8³ would be too few: 4³ cuts 1200.
        assert_eq!(brick_size_for([48, 40, 40]), 4);
        assert_eq!(brick_size_for([256, 256, 256]), 16);
        // Too small for a thousand of any: the smallest edge.
        assert_eq!(brick_size_for([8, 8, 8]), 4);
    }
}
