//! What changed, by slot: the journal that a viewer reads to send only
//! what a step changed ([`AdaptiveMesh::take_changes`]) and that the
//! modeler's undo record reads ([`AdaptiveMesh::changed_since_made`]).

use super::*;

/// The slots of an [`AdaptiveMesh`] that changed since the last
/// [`AdaptiveMesh::take_changes`], each listed once, in the order of their
/// first change: what a viewer must send again to show the surface.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Changes {
    /// Vertices made or moved (position or normal).
    pub vertices: Vec<u32>,
    /// Faces made, removed, or whose corners were renamed or moved.
    pub faces: Vec<u32>,
}

impl Changes {
    /// Whether nothing changed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty() && self.faces.is_empty()
    }
}

/// Collects [`Changes`], each slot once: a flag per slot, set while listed.
#[derive(Clone, Debug, Default)]
pub(super) struct Journal {
    vertex_listed: Vec<bool>,
    face_listed: Vec<bool>,
    changes: Changes,
    /// Every vertex and face slot changed since the surface was made or
    /// compacted ([`AdaptiveMesh::changed_since_made`]).
    ever: [Vec<bool>; 2],
}

pub(super) fn mark(flags: &mut Vec<bool>, i: u32) {
    let k = i as usize;
    if k >= flags.len() {
        flags.resize((k + 1).max(2 * flags.len()), false);
    }
    flags[k] = true;
}

pub(super) fn list_once(listed: &mut Vec<bool>, list: &mut Vec<u32>, i: u32) {
    if !listed.get(i as usize).copied().unwrap_or(false) {
        mark(listed, i);
        list.push(i);
    }
}

impl Journal {
    pub(super) fn vertex(&mut self, v: u32) {
        list_once(&mut self.vertex_listed, &mut self.changes.vertices, v);
        mark(&mut self.ever[0], v);
    }

    pub(super) fn face(&mut self, f: u32) {
        list_once(&mut self.face_listed, &mut self.changes.faces, f);
        mark(&mut self.ever[1], f);
    }

    pub(super) fn take(&mut self) -> Changes {
        let changes = std::mem::take(&mut self.changes);
        for &v in &changes.vertices {
            self.vertex_listed[v as usize] = false;
        }
        for &f in &changes.faces {
            self.face_listed[f as usize] = false;
        }
        changes
    }
}

/// The arrays of an [`AdaptiveMesh`] by slot, removed vertices and faces
/// included (flagged dead): a viewer mirrors these and sends again only
/// the slots [`AdaptiveMesh::take_changes`] lists. [`AdaptiveMesh::to_mesh`]
/// keeps the live slots in this order.
#[derive(Clone, Copy, Debug)]
pub struct Slots<'a> {
    /// Positions (after the last step).
    pub positions: &'a [DVec3],
    /// The deformation's normals (eq. 2).
    pub normals: &'a [DVec3],
    /// Whether each vertex slot is live.
    pub vertex_alive: &'a [bool],
    /// Faces, three vertex slots each.
    pub faces: &'a [[u32; 3]],
    /// Whether each face slot is live.
    pub face_alive: &'a [bool],
}

impl AdaptiveMesh {
    /// The surface's arrays by slot, dead ones included.
    #[must_use]
    pub fn slots(&self) -> Slots<'_> {
        Slots {
            positions: &self.pos,
            normals: &self.nrm,
            vertex_alive: &self.vertex_alive,
            faces: &self.faces,
            face_alive: &self.face_alive,
        }
    }

    /// The slots changed since the last call (or since the surface was
    /// made), each once; the list starts afresh. A step costs what it
    /// touches, and so does this: a viewer that sends only these slots
    /// sends what a gesture changed, not the mesh.
    pub fn take_changes(&mut self) -> Changes {
        self.journal.take()
    }

    /// Flags of the vertex and face slots that any step changed since the
    /// surface was made or compacted, whatever [`Self::take_changes`] has
    /// handed out (a slot past the end of a list is unchanged): what an undo
    /// record of the whole gesture needs.
    #[must_use]
    pub fn changed_since_made(&self) -> [&[bool]; 2] {
        [&self.journal.ever[0], &self.journal.ever[1]]
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;

    /// A mirror of the slots that copies only what [`AdaptiveMesh::take_changes`]
    /// lists after each step equals the surface after every step (so a viewer
    /// that sends only those slots shows the surface), each slot is listed
    /// once, and a small tool's steps list a small part of the mesh.
    #[test]
    fn the_changes_a_step_lists_are_all_that_changed() {
        use spacewarp::blend::Sweeper;
        use spacewarp::math::screw::AffineLog;
        use spacewarp::tool::{Field, Tool};
        let sphere = crate::primitives::icosphere(1.0, 4);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.06)).unwrap();
        assert!(am.take_changes().is_empty(), "a new surface lists nothing");
        let s = am.slots();
        let (mut pos, mut nrm, mut faces, mut alive) =
            (s.positions.to_vec(), s.normals.to_vec(), s.faces.to_vec(), s.face_alive.to_vec());
        let h = DVec3::new(0.3, -0.5, 0.8).normalize();
        let field = Field::new(Tool::ball(h, 0.05).unwrap(), 0.1).unwrap();
        let f = Sweeper::new(field, AffineLog::translation(h * 0.2), None, false).unwrap();
        let (mut listed, mut collapses) = (0, 0);
        for (k, step) in f.steps().iter().enumerate() {
            collapses += am.step(step).collapses;
            let changes = am.take_changes();
            let mut once = changes.vertices.clone();
            once.sort_unstable();
            once.dedup();
            assert_eq!(once.len(), changes.vertices.len(), "step {k}: a vertex listed twice");
            let s = am.slots();
            pos.resize(s.positions.len(), DVec3::NAN);
            nrm.resize(s.positions.len(), DVec3::NAN);
            faces.resize(s.faces.len(), [NONE; 3]);
            alive.resize(s.faces.len(), false);
            for &v in &changes.vertices {
                pos[v as usize] = s.positions[v as usize];
                nrm[v as usize] = s.normals[v as usize];
            }
            for &g in &changes.faces {
                faces[g as usize] = s.faces[g as usize];
                alive[g as usize] = s.face_alive[g as usize];
            }
            assert_eq!(alive, s.face_alive, "step {k}");
            for (g, t) in s.faces.iter().enumerate() {
                if s.face_alive[g] {
                    assert_eq!(faces[g], *t, "step {k}: face {g}");
                }
            }
            for (v, p) in s.positions.iter().enumerate() {
                if s.vertex_alive[v] {
                    assert_eq!((pos[v], nrm[v]), (*p, s.normals[v]), "step {k}: vertex {v}");
                }
            }
            listed += changes.vertices.len();
            let live = s.vertex_alive.iter().filter(|a| **a).count();
            assert_eq!(am.vertex_count(), live, "step {k}");
        }
        assert!(collapses > 0 && am.slots().positions.len() > sphere.vertex_count(), "the pull refines and decimates");
        // The tool's reach (0.15 about a path of 0.2) holds a few per cent of the vertices.
        let per_step = listed / f.steps().len();
        assert!(per_step * 10 < am.vertex_count(), "{per_step} vertices listed a step of {}", am.vertex_count());
    }
}
