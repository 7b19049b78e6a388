//! The static scene the control page draws: visible geoms (from the compiled model, so meshes are
//! already in their geom frames) and one binary blob with every mesh's vertices and faces.
//!
//! Per-frame poses come separately, on the websocket, as body positions and quaternions.

use crate::AdroitModel;
use mujoco_rs::prelude::*;
use serde::Serialize;

/// One drawable geom.
#[derive(Debug, Clone, Serialize)]
pub struct SceneGeom {
    /// Geom name (may be empty).
    pub name: String,
    /// Body it is attached to (index into the websocket's `bodies`).
    pub body: usize,
    /// `plane`, `sphere`, `capsule`, `ellipsoid`, `cylinder`, `box` or `mesh`.
    pub kind: &'static str,
    /// MuJoCo size parameters, m.
    pub size: [f64; 3],
    /// Position in the body frame, m.
    pub pos: [f64; 3],
    /// Orientation in the body frame (w, x, y, z).
    pub quat: [f64; 4],
    /// Colour (material colour when it has one).
    pub rgba: [f32; 4],
    /// Mesh index for `mesh` geoms.
    pub mesh: Option<usize>,
}

/// Where one mesh lies in the blob.
#[derive(Debug, Clone, Serialize)]
pub struct SceneMesh {
    /// Mesh name.
    pub name: String,
    /// Offset (in f32 values) of its vertices in the vertex section.
    pub vert_offset: usize,
    /// Vertex count.
    pub vert_count: usize,
    /// Offset (in u32 values) of its faces in the face section.
    pub face_offset: usize,
    /// Face count (triangles).
    pub face_count: usize,
}

/// The scene document (`GET /api/scene`) plus the mesh blob (`GET /api/scene/meshes.bin`).
#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    /// Body names in model order.
    pub bodies: Vec<String>,
    /// Each body's parent (index into `bodies`; the world body is its own parent).
    pub parents: Vec<usize>,
    /// Visible geoms (groups 0–2, as MuJoCo's viewer shows by default).
    pub geoms: Vec<SceneGeom>,
    /// Meshes in the blob.
    pub meshes: Vec<SceneMesh>,
    /// Index of the ball body.
    pub object_body: usize,
    /// Target marker radius, m (its position is in every state message).
    pub target_radius_m: f64,
    /// Blob layout: little-endian u32 vertex-value count, u32 face-index count, then that many
    /// f32 vertex coordinates, then u32 face indices (local to each mesh).
    #[serde(skip)]
    pub blob: Vec<u8>,
}

impl Scene {
    /// Builds the scene from the relocate model.
    pub fn from_model(model: &AdroitModel) -> Scene {
        Self::from_mj_model(model.mj_model())
    }

    /// Builds the scene of any task's model (door, hammer and nail, pen and target included:
    /// every visible geom of groups 0–2). `object_body` is the body named `Object` (the ball,
    /// hammer or pen; door has none, so 0).
    pub fn from_task_model(model: &crate::TaskModel) -> Scene {
        Self::from_mj_model(model.mj_model())
    }

    fn from_mj_model(m: &MjModel) -> Scene {
        let nbody = m.ffi().nbody as usize;
        let bodies: Vec<String> =
            (0..nbody).map(|i| m.id_to_name(MjtObjBase::mjOBJ_BODY, i).unwrap_or("").to_string()).collect();
        let mut geoms = Vec::new();
        for (g, ty) in m.geom_type().iter().enumerate() {
            if !(0..=2).contains(&m.geom_group()[g]) {
                continue;
            }
            let kind = match *ty as i32 {
                0 => "plane",
                2 => "sphere",
                3 => "capsule",
                4 => "ellipsoid",
                5 => "cylinder",
                6 => "box",
                7 => "mesh",
                _ => continue,
            };
            let mat = m.geom_matid()[g];
            let rgba = if mat >= 0 { m.mat_rgba()[mat as usize] } else { m.geom_rgba()[g] };
            let data = m.geom_dataid()[g];
            geoms.push(SceneGeom {
                name: m.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("").to_string(),
                body: m.geom_bodyid()[g] as usize,
                kind,
                size: m.geom_size()[g],
                pos: m.geom_pos()[g],
                quat: m.geom_quat()[g],
                rgba,
                mesh: (kind == "mesh" && data >= 0).then_some(data as usize),
            });
        }
        let (mut verts, mut faces, mut meshes) = (Vec::<f32>::new(), Vec::<u32>::new(), Vec::new());
        let (mv, mf) = (m.mesh_vert(), m.mesh_face());
        for k in 0..m.ffi().nmesh as usize {
            let (va, vn) = (m.mesh_vertadr()[k] as usize, m.mesh_vertnum()[k] as usize);
            let (fa, fnum) = (m.mesh_faceadr()[k] as usize, m.mesh_facenum()[k] as usize);
            meshes.push(SceneMesh {
                name: m.id_to_name(MjtObjBase::mjOBJ_MESH, k).unwrap_or("").to_string(),
                vert_offset: verts.len(),
                vert_count: vn,
                face_offset: faces.len(),
                face_count: fnum,
            });
            verts.extend(mv[va..va + vn].iter().flatten());
            faces.extend(mf[fa..fa + fnum].iter().flatten().map(|&i| i as u32));
        }
        let mut blob = Vec::with_capacity(8 + 4 * (verts.len() + faces.len()));
        blob.extend_from_slice(&(verts.len() as u32).to_le_bytes());
        blob.extend_from_slice(&(faces.len() as u32).to_le_bytes());
        verts.iter().for_each(|v| blob.extend_from_slice(&v.to_le_bytes()));
        faces.iter().for_each(|f| blob.extend_from_slice(&f.to_le_bytes()));
        let object_body = bodies.iter().position(|b| b == "Object").unwrap_or(0);
        let parents = m.body_parentid().iter().map(|&p| usize::try_from(p).unwrap_or(0)).collect();
        Scene { bodies, parents, geoms, meshes, object_body, target_radius_m: 0.07, blob }
    }
}
