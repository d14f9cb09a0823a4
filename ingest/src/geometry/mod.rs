//! Reference geometry in the formats survey and modelling tools use: glTF 2.0 /
//! GLB and PLY meshes, PLY and LAS point clouds; readers validate, writers make
//! files that open in Blender, MeshLab and CloudCompare.

pub(crate) mod checks;
pub mod glb;
pub mod las;
pub mod ply;
