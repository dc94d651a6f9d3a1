//! Facts about the ICT-FaceKit "Face Model Light" topology, the reference
//! subject bundled with movemap.

use std::ops::Range;

/// A named vertex range of the ICT-FaceKit topology (from its README).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IctRegion {
    /// Name, in snake case (`face`, `head_neck`, `eyeball_left`, …).
    pub name: &'static str,
    /// Vertex ids in the original ICT OBJ files.
    pub vertices: Range<u32>,
    /// Polygon (face) indices in the original ICT OBJ files.
    pub faces: Range<u32>,
}

/// All regions of the ICT-FaceKit topology, in vertex order.
pub const ICT_REGIONS: [IctRegion; 17] = [
    IctRegion {
        name: "face",
        vertices: 0..9409,
        faces: 0..9230,
    },
    IctRegion {
        name: "head_neck",
        vertices: 9409..11248,
        faces: 9230..11144,
    },
    IctRegion {
        name: "mouth_socket",
        vertices: 11248..13294,
        faces: 11144..13226,
    },
    IctRegion {
        name: "eye_socket_left",
        vertices: 13294..13678,
        faces: 13226..13630,
    },
    IctRegion {
        name: "eye_socket_right",
        vertices: 13678..14062,
        faces: 13630..14034,
    },
    IctRegion {
        name: "gums_tongue",
        vertices: 14062..17039,
        faces: 14034..17006,
    },
    IctRegion {
        name: "teeth",
        vertices: 17039..21451,
        faces: 17006..21496,
    },
    IctRegion {
        name: "eyeball_left",
        vertices: 21451..23021,
        faces: 21496..23094,
    },
    IctRegion {
        name: "eyeball_right",
        vertices: 23021..24591,
        faces: 23094..24692,
    },
    IctRegion {
        name: "lacrimal_fluid_left",
        vertices: 24591..24795,
        faces: 24692..24855,
    },
    IctRegion {
        name: "lacrimal_fluid_right",
        vertices: 24795..24999,
        faces: 24855..25018,
    },
    IctRegion {
        name: "eye_blend_left",
        vertices: 24999..25023,
        faces: 25018..25033,
    },
    IctRegion {
        name: "eye_blend_right",
        vertices: 25023..25047,
        faces: 25033..25048,
    },
    IctRegion {
        name: "eye_occlusion_left",
        vertices: 25047..25199,
        faces: 25048..25176,
    },
    IctRegion {
        name: "eye_occlusion_right",
        vertices: 25199..25351,
        faces: 25176..25304,
    },
    IctRegion {
        name: "eyelashes_left",
        vertices: 25351..26035,
        faces: 25304..25844,
    },
    IctRegion {
        name: "eyelashes_right",
        vertices: 26035..26719,
        faces: 25844..26384,
    },
];

/// The paper's three feature points on the ICT topology (vertex ids, the
/// same in the bundled reference): left temple, right temple, nose tip
/// (left = the subject's, +x). Found on the neutral: the face-region vertices
/// of largest |x| halfway between eye corners and brows, and of largest z.
///
/// The ICT shapes are already registered, and the nose tip moves with some of
/// them (up to 3.2 mm in `mouthLeft`), so the bundled reference is used
/// without normalisation (a rigid fit over ICT's rigid vertices is no better:
/// that set holds jaw vertices, leaving 2.5 mm in `jawOpen`); these points
/// serve for shapes that need the paper's normalisation.
pub const ICT_FEATURES: [u32; 3] = [8441, 8165, 4841];

/// Polygon count of the full ICT topology.
pub const ICT_FACE_COUNT: u32 = 26384;

/// Vertex count of the full ICT topology.
pub const ICT_VERTEX_COUNT: u32 = 26719;

/// The regions the bundled reference keeps: what a frontal view of the face
/// shows (face, head and neck, eyeballs for gaze). Mouth interior, teeth and
/// sockets are hidden in the neutral frontal view; eyelashes and the
/// transparent eye meshes would hide the eyelids from the map.
pub const BUNDLED_REGIONS: [&str; 4] = ["face", "head_neck", "eyeball_left", "eyeball_right"];

/// The ICT vertex ids the bundled reference keeps, in order. Face and head
/// keep their ICT ids (`0..11248`), so the ICT landmark ids stay valid; the
/// eyeballs follow from 11248 on.
pub fn bundled_vertex_ids() -> Vec<u32> {
    ICT_REGIONS
        .iter()
        .filter(|r| BUNDLED_REGIONS.contains(&r.name))
        .flat_map(|r| r.vertices.clone())
        .collect()
}

/// The region an ICT vertex id belongs to.
pub fn region_of(vertex: u32) -> Option<&'static IctRegion> {
    ICT_REGIONS.iter().find(|r| r.vertices.contains(&vertex))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_tile_the_topology() {
        let (mut next_vertex, mut next_face) = (0, 0);
        for region in &ICT_REGIONS {
            assert_eq!(region.vertices.start, next_vertex, "{}", region.name);
            assert_eq!(region.faces.start, next_face, "{}", region.name);
            next_vertex = region.vertices.end;
            next_face = region.faces.end;
        }
        assert_eq!(next_vertex, ICT_VERTEX_COUNT);
        assert_eq!(next_face, ICT_FACE_COUNT);
        let ids = bundled_vertex_ids();
        assert_eq!(ids.len(), 11248 + 2 * 1570);
        assert_eq!(ids[11248], 21451);
        assert_eq!(region_of(9409).map(|r| r.name), Some("head_neck"));
    }
}
