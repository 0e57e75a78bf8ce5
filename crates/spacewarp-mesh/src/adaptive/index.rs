//! The adaptive surface's spatial indices: vertices by position
//! ([`Grid`]) and faces by their bounding boxes ([`FaceIndex`]), both kept
//! up to date by every move, split, collapse, flip and vertex removal, so
//! that a query costs what it finds, not what the mesh holds.
//!
//! The face index is a hierarchy of loose hash grids, written here rather
//! than taken from a crate: the surface changes by a few faces at a time,
//! millions of times a gesture, and each change must cost a hash lookup,
//! not a rebalancing. rstar's R*-tree (used elsewhere in the project for
//! static point sets) inserts by descending and splitting nodes and removes
//! by an envelope search; a bounding-volume tree refits its ancestors on
//! every move. Here a face lives in the cells of one level, chosen from its
//! box alone: a move that keeps the box in the same cells (at most eight) of
//! the same level changes nothing, and any other change is a removal from
//! a few short lists and a push onto others.

use glam::DVec3;
use rustc_hash::FxHashMap;
use spacewarp::Aabb;

/// No entry (a face not in the index).
const ABSENT: u8 = u8::MAX;

/// Levels of the face index: level ℓ holds the faces whose box's largest side
/// is at most 2^ℓ L_max (and more than half that), in cells of that side.
/// Past the last level, which reaches far beyond the surface's reach
/// (2³⁰ L_max, [`super::MAX_REACH`]), faces are listed apart.
const LEVELS: usize = 40;

/// ⌊x⌋ as an integer, saturated (NaN gives 0): `x.floor() as i64`, without
/// a call to the floor function (the x86-64 baseline has no instruction
/// for it, and every query computes six). A float whose truncation is
/// above it is negative and not whole, so ⌊x⌋ is one less.
pub(super) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// A uniform grid of vertex indices, of cell L_max.
#[derive(Clone, Debug)]
pub(super) struct Grid {
    pub(super) cell: f64,
    pub(super) cells: FxHashMap<(i32, i32, i32), Vec<u32>>,
}

impl Grid {
    pub(super) fn new(cell: f64) -> Self {
        Self { cell, cells: FxHashMap::default() }
    }
    fn key(&self, p: DVec3) -> (i32, i32, i32) {
        let k = p / self.cell;
        let cell = |x: f64| floor_i64(x).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
        (cell(k.x), cell(k.y), cell(k.z))
    }
    pub(super) fn insert(&mut self, v: u32, p: DVec3) {
        let k = self.key(p);
        self.cells.entry(k).or_default().push(v);
    }
    pub(super) fn remove(&mut self, v: u32, p: DVec3) {
        let k = self.key(p);
        if let Some(c) = self.cells.get_mut(&k) {
            if let Some(i) = c.iter().position(|&x| x == v) {
                c.swap_remove(i);
            }
        }
    }
    pub(super) fn moved(&mut self, v: u32, from: DVec3, to: DVec3) {
        if self.key(from) != self.key(to) {
            self.remove(v, from);
            self.insert(v, to);
        }
    }
    /// Renames every listed vertex v to `map[v]`, with each cell's list in
    /// increasing order and no cell left empty: the grid that inserting the
    /// renamed vertices in order makes.
    pub(super) fn renumber(&mut self, map: &[u32]) {
        self.cells.retain(|_, c| !c.is_empty());
        for c in self.cells.values_mut() {
            for v in c.iter_mut() {
                *v = map[*v as usize];
            }
            c.sort_unstable();
        }
    }

    /// Candidates in the box (a superset: whole cells).
    pub(super) fn query(&self, b: &Aabb, out: &mut Vec<u32>) {
        let (lo, hi) = (self.key(b.min()), self.key(b.max()));
        let count = (i64::from(hi.0 - lo.0) + 1) * (i64::from(hi.1 - lo.1) + 1) * (i64::from(hi.2 - lo.2) + 1);
        if count > self.cells.len() as i64 {
            for (k, c) in &self.cells {
                if (lo.0..=hi.0).contains(&k.0) && (lo.1..=hi.1).contains(&k.1) && (lo.2..=hi.2).contains(&k.2) {
                    out.extend_from_slice(c);
                }
            }
            return;
        }
        for i in lo.0..=hi.0 {
            for j in lo.1..=hi.1 {
                for k in lo.2..=hi.2 {
                    if let Some(c) = self.cells.get(&(i, j, k)) {
                        out.extend_from_slice(c);
                    }
                }
            }
        }
    }
}

type Key = (i64, i64, i64);

/// Where a face is: its level and the range of cells its box meets, or
/// [`ABSENT`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Slot {
    level: u8,
    lo: Key,
    hi: Key,
}

const NOWHERE: Slot = Slot { level: ABSENT, lo: (0, 0, 0), hi: (0, 0, 0) };

#[derive(Clone, Debug, Default)]
struct Level {
    faces: usize,
    cells: FxHashMap<Key, Vec<u32>>,
}

/// Faces by their bounding boxes: a hierarchy of hash grids.
///
/// A face whose box has largest side s goes to the lowest level ℓ with
/// s ≤ 2^ℓ L_max, and is listed in each cell of that level's grid (of side
/// 2^ℓ L_max) that its box meets: two at most along each axis, eight in all.
/// A box B meets only faces listed in the cells it meets itself (a point
/// common to both boxes lies in one cell of each); a query reports each face
/// once, from the first cell along each axis that both meet. Levels with no
/// face are skipped, so on a surface whose faces are short a query looks at
/// one to eight cells of one level, whatever the number of faces, and a long
/// face costs its query what a short one costs at its own level. Faces of
/// non-finite or enormous boxes are listed apart and always reported.
#[derive(Clone, Debug)]
pub(super) struct FaceIndex {
    base: f64,
    levels: Vec<Level>,
    /// Each face's slot, by face id (grown as faces are made).
    slots: Vec<Slot>,
    /// Each face's box, by face id: a query reports only the faces whose
    /// boxes meet its own, without reading the mesh.
    bounds: Vec<(DVec3, DVec3)>,
    /// Faces beyond the last level, or with a box that is not finite.
    apart: Vec<u32>,
}

/// Whether a slot stands for the list kept apart.
const APART: u8 = LEVELS as u8;

/// Calls `visit` with the cells of a key range, in order (loops, not a
/// chain of iterators: this is the index's innermost loop).
fn for_each_cell(lo: Key, hi: Key, mut visit: impl FnMut(Key)) {
    for i in lo.0..=hi.0 {
        for j in lo.1..=hi.1 {
            for k in lo.2..=hi.2 {
                visit((i, j, k));
            }
        }
    }
}

fn in_range(k: Key, lo: Key, hi: Key) -> bool {
    (lo.0..=hi.0).contains(&k.0) && (lo.1..=hi.1).contains(&k.1) && (lo.2..=hi.2).contains(&k.2)
}

impl FaceIndex {
    /// An empty index for a surface of longest edge `edge_max`.
    pub(super) fn new(edge_max: f64) -> Self {
        Self {
            base: edge_max,
            levels: vec![Level::default(); LEVELS],
            slots: Vec::new(),
            bounds: Vec::new(),
            apart: Vec::new(),
        }
    }

    /// Renames every face f to `map[f]` (`u32::MAX` for faces no longer
    /// alive, which the index no longer lists), `live` faces in all, with
    /// each cell's list and the faces kept apart in increasing order: the
    /// index that updating the renamed faces in order makes.
    pub(super) fn renumber(&mut self, map: &[u32], live: usize) {
        let rename = |list: &mut Vec<u32>| {
            for f in list.iter_mut() {
                *f = map[*f as usize];
            }
            list.sort_unstable();
        };
        for level in &mut self.levels {
            level.cells.retain(|_, c| !c.is_empty());
            level.cells.values_mut().for_each(rename);
        }
        rename(&mut self.apart);
        let mut slots = vec![NOWHERE; live];
        let mut bounds = vec![(DVec3::ZERO, DVec3::ZERO); live];
        for (old, &new) in map.iter().enumerate() {
            if let (Some(s), Some(b)) = (slots.get_mut(new as usize), bounds.get_mut(new as usize)) {
                *s = self.slots[old];
                *b = self.bounds[old];
            }
        }
        self.slots = slots;
        self.bounds = bounds;
    }

    /// The side of the cells of `level`.
    fn cell(&self, level: usize) -> f64 {
        // Exact: every cell side is L_max times a power of two, as the
        // doubling in `slot_of` makes it.
        self.base * (1u64 << level) as f64
    }

    fn key(p: DVec3, cell: f64) -> Key {
        let k = p / cell;
        (floor_i64(k.x), floor_i64(k.y), floor_i64(k.z))
    }

    /// Where a face of box (lo, hi) goes.
    fn slot_of(&self, lo: DVec3, hi: DVec3) -> Slot {
        let side = (hi - lo).max_element();
        let apart = Slot { level: APART, ..NOWHERE };
        if !(lo.is_finite() && hi.is_finite() && side.is_finite()) {
            return apart;
        }
        let mut level = 0;
        let mut cell = self.base;
        while side > cell {
            level += 1;
            cell *= 2.0;
            if level == LEVELS {
                return apart;
            }
        }
        Slot { level: level as u8, lo: Self::key(lo, cell), hi: Self::key(hi, cell) }
    }

    /// The box of a face's corners.
    fn box_of(t: [DVec3; 3]) -> (DVec3, DVec3) {
        (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]))
    }

    /// Where a face with corners `t` and box `b` (theirs) goes.
    fn slot_of_face(&self, t: [DVec3; 3], (lo, hi): (DVec3, DVec3)) -> Slot {
        // (min and max would skip a NaN corner.)
        if t.iter().all(|p| p.is_finite()) {
            self.slot_of(lo, hi)
        } else {
            Slot { level: APART, ..NOWHERE }
        }
    }

    fn slot_of_corners(&self, t: Option<[DVec3; 3]>) -> Slot {
        t.map_or(NOWHERE, |t| self.slot_of_face(t, Self::box_of(t)))
    }

    /// Puts the face with corners `t` where its box says, or takes it out
    /// (`None`: a face no longer alive).
    pub(super) fn update(&mut self, face: u32, t: Option<[DVec3; 3]>) {
        let f = face as usize;
        if self.slots.len() <= f {
            self.slots.resize(f + 1, NOWHERE);
            self.bounds.resize(f + 1, (DVec3::ZERO, DVec3::ZERO));
        }
        // The box once: kept for queries, and it places the face.
        let want = match t {
            None => NOWHERE,
            Some(t) => {
                self.bounds[f] = Self::box_of(t);
                self.slot_of_face(t, self.bounds[f])
            }
        };
        let have = self.slots[f];
        if want == have {
            return;
        }
        self.take_out(face, have);
        match want.level {
            ABSENT => {}
            APART => self.apart.push(face),
            l => {
                let level = &mut self.levels[l as usize];
                level.faces += 1;
                for_each_cell(want.lo, want.hi, |k| level.cells.entry(k).or_default().push(face));
            }
        }
        self.slots[f] = want;
    }

    fn take_out(&mut self, face: u32, slot: Slot) {
        let drop_from = |list: &mut Vec<u32>| {
            if let Some(i) = list.iter().position(|&x| x == face) {
                list.swap_remove(i);
            }
        };
        match slot.level {
            ABSENT => {}
            APART => drop_from(&mut self.apart),
            l => {
                let level = &mut self.levels[l as usize];
                level.faces -= 1;
                for_each_cell(slot.lo, slot.hi, |k| {
                    if let Some(list) = level.cells.get_mut(&k) {
                        drop_from(list);
                        if list.is_empty() {
                            level.cells.remove(&k);
                        }
                    }
                });
            }
        }
    }

    /// Calls `visit` with every face whose box meets `b` (each once), and
    /// the faces kept apart.
    pub(super) fn query(&self, b: &Aabb, mut visit: impl FnMut(u32)) {
        let (bmin, bmax) = (b.min(), b.max());
        for (l, level) in self.levels.iter().enumerate() {
            if level.faces == 0 {
                continue;
            }
            let cell = self.cell(l);
            let (lo, hi) = (Self::key(b.min(), cell), Self::key(b.max(), cell));
            // A face listed in several cells that b meets is reported from
            // the first along each axis.
            let mut report = |k: Key, list: &Vec<u32>| {
                for &f in list {
                    let s = &self.slots[f as usize];
                    let (fmin, fmax) = self.bounds[f as usize];
                    if k == (s.lo.0.max(lo.0), s.lo.1.max(lo.1), s.lo.2.max(lo.2))
                        && fmin.cmple(bmax).all()
                        && bmin.cmple(fmax).all()
                    {
                        visit(f);
                    }
                }
            };
            let span = |a: i64, z: i64| u64::try_from(i128::from(z) - i128::from(a) + 1).unwrap_or(0);
            let count = span(lo.0, hi.0).saturating_mul(span(lo.1, hi.1)).saturating_mul(span(lo.2, hi.2));
            if count > level.cells.len() as u64 {
                for (&k, list) in &level.cells {
                    if in_range(k, lo, hi) {
                        report(k, list);
                    }
                }
                continue;
            }
            for_each_cell(lo, hi, |k| {
                if let Some(list) = level.cells.get(&k) {
                    report(k, list);
                }
            });
        }
        self.apart.iter().for_each(|&f| visit(f));
    }

    /// Calls `visit` with every face whose box's largest side may exceed
    /// `side` (those of the levels above it, and those kept apart), each once.
    pub(super) fn larger_than(&self, side: f64, mut visit: impl FnMut(u32)) {
        let mut cell = self.base;
        for level in &self.levels {
            // Level ℓ holds sides in (cell/2, cell].
            if cell > side && level.faces > 0 {
                for (&k, list) in &level.cells {
                    list.iter().filter(|&&f| self.slots[f as usize].lo == k).for_each(|&f| visit(f));
                }
            }
            cell *= 2.0;
        }
        self.apart.iter().for_each(|&f| visit(f));
    }

    /// Whether the face is listed where its corners `t` say (`None`: not at
    /// all), once in each of its cells, for the tests of the surface's
    /// consistency.
    pub(super) fn holds(&self, face: u32, t: Option<[DVec3; 3]>) -> bool {
        let want = self.slot_of_corners(t);
        let have = self.slots.get(face as usize).copied().unwrap_or(NOWHERE);
        let once = |list: Option<&Vec<u32>>| list.is_some_and(|l| l.iter().filter(|&&x| x == face).count() == 1);
        want == have
            && match have.level {
                ABSENT => true,
                APART => once(Some(&self.apart)),
                l => {
                    let mut all = true;
                    for_each_cell(have.lo, have.hi, |k| all &= once(self.levels[l as usize].cells.get(&k)));
                    all
                }
            }
    }

    /// The number of faces listed.
    pub(super) fn len(&self) -> usize {
        self.levels.iter().map(|l| l.faces).sum::<usize>() + self.apart.len()
    }
}

/// The indices' contents in a form that compares equal when they list the
/// same things in the same order (hash maps sorted by key), for tests.
#[cfg(test)]
pub(super) fn canonical(grid: &Grid, boxes: &FaceIndex) -> String {
    let mut cells: Vec<_> = grid.cells.iter().filter(|(_, c)| !c.is_empty()).collect();
    cells.sort_unstable_by_key(|(k, _)| **k);
    let mut out = format!("grid {} {cells:?}\n", grid.cell);
    for (l, level) in boxes.levels.iter().enumerate() {
        let mut cells: Vec<_> = level.cells.iter().collect();
        cells.sort_unstable_by_key(|(k, _)| **k);
        out += &format!("level {l}: {} {cells:?}\n", level.faces);
    }
    out + &format!("slots {:?}\nbounds {:?}\napart {:?}", boxes.slots, boxes.bounds, boxes.apart)
}

#[cfg(test)]
mod floor_tests {
    use super::floor_i64;

    #[test]
    fn floor_i64_is_floor_then_a_saturating_cast() {
        let mut xs = vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0f64.powi(52) + 0.5, -(2.0f64.powi(53)) - 2.0];
        xs.extend([
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            9.3e18,
            -9.3e18,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ]);
        xs.extend([-(2.0f64.powi(63)), 2.0f64.powi(63), -(1.0 - f64::EPSILON / 2.0), 1.0 - f64::EPSILON / 2.0]);
        let mut seed = 3u64;
        for _ in 0..10_000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            xs.push(f64::from_bits(seed));
            xs.push((seed >> 11) as f64 / 1024.0 - 4.5e12);
        }
        for x in xs {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x:e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream in [0, 1).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn boxes_meet(t: [DVec3; 3], b: &Aabb) -> bool {
        let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        lo.cmple(b.max()).all() && b.min().cmple(hi).all()
    }

    /// A face of a size between 5·10⁻⁶ and 500, in [−2, 2]³.
    fn random_face(next: &mut dyn FnMut() -> f64) -> [DVec3; 3] {
        let size = 0.05 * 10f64.powf(next() * 8.0 - 4.0);
        let at = DVec3::new(next(), next(), next()) * 4.0 - 2.0;
        [0, 1, 2].map(|_| at + DVec3::new(next(), next(), next()) * size)
    }

    /// Every face whose box meets a query box is reported, for faces of
    /// sizes over eight orders of magnitude, after moves that change their
    /// cells and levels, and removals.
    #[test]
    fn a_query_finds_every_face_whose_box_meets_it() {
        let mut next = uniform(7);
        let mut index = FaceIndex::new(0.05);
        let mut faces: Vec<Option<[DVec3; 3]>> = Vec::new();
        for f in 0..2000u32 {
            let t = random_face(&mut next);
            index.update(f, Some(t));
            faces.push(Some(t));
        }
        for round in 0..4 {
            // Move, grow, shrink and remove some.
            for (f, face) in faces.iter_mut().enumerate() {
                let r = next();
                if r < 0.3 {
                    let t = random_face(&mut next);
                    *face = Some(t);
                    index.update(f as u32, Some(t));
                } else if r < 0.35 {
                    *face = None;
                    index.update(f as u32, None);
                }
            }
            assert_eq!(index.len(), faces.iter().flatten().count(), "round {round}");
            for (f, t) in faces.iter().enumerate() {
                assert!(index.holds(f as u32, *t), "round {round}: face {f}");
            }
            for q in 0..200 {
                let size = 0.05 * 10f64.powf(next() * 6.0 - 3.0);
                let at = DVec3::new(next(), next(), next()) * 4.0 - 2.0;
                let b = Aabb::new(at, at + DVec3::new(next(), next(), next()) * size);
                let mut found = Vec::new();
                index.query(&b, |f| found.push(f));
                let mut unique = found.clone();
                unique.sort_unstable();
                unique.dedup();
                assert_eq!(unique.len(), found.len(), "round {round}, query {q}: a face reported twice");
                for (f, t) in faces.iter().enumerate() {
                    if let Some(t) = t {
                        if boxes_meet(*t, &b) {
                            assert!(
                                unique.binary_search(&(f as u32)).is_ok(),
                                "round {round}, query {q}: face {f} missed"
                            );
                        }
                    }
                }
            }
        }
    }

    /// A face exactly as large as its level allows, whose box touches the
    /// query box only at a corner, is found (the boundaries of levels and
    /// cells are exact).
    #[test]
    fn boxes_touching_at_a_level_boundary_are_found() {
        let mut index = FaceIndex::new(1.0);
        for (f, side) in [1.0, 2.0, 0.5, 4.0].into_iter().enumerate() {
            let lo = DVec3::splat(-side);
            index.update(f as u32, Some([lo, DVec3::ZERO, DVec3::new(-side, 0.0, -side)]));
        }
        let b = Aabb::new(DVec3::ZERO, DVec3::splat(0.25));
        let mut found = Vec::new();
        index.query(&b, |f| found.push(f));
        found.sort_unstable();
        assert_eq!(found, vec![0, 1, 2, 3]);
    }

    /// Non-finite and enormous faces are always reported, and the faces
    /// larger than a side are those listed above it.
    #[test]
    fn faces_apart_and_large_faces() {
        let mut index = FaceIndex::new(1.0);
        index.update(0, Some([DVec3::NAN, DVec3::ZERO, DVec3::ONE]));
        index.update(1, Some([DVec3::ZERO, DVec3::splat(1e300), DVec3::ONE]));
        index.update(2, Some([DVec3::ZERO, DVec3::splat(3.0), DVec3::ONE]));
        index.update(3, Some([DVec3::ZERO, DVec3::splat(0.1), DVec3::ONE]));
        let far = Aabb::new(DVec3::splat(-50.0), DVec3::splat(-49.0));
        let mut found = Vec::new();
        index.query(&far, |f| found.push(f));
        found.sort_unstable();
        assert_eq!(found, vec![0, 1]);
        let mut large = Vec::new();
        index.larger_than(2.0, |f| large.push(f));
        large.sort_unstable();
        assert_eq!(large, vec![0, 1, 2]);
        index.update(1, None);
        index.update(0, Some([DVec3::ZERO, DVec3::splat(0.1), DVec3::ONE]));
        assert!(index.holds(0, Some([DVec3::ZERO, DVec3::splat(0.1), DVec3::ONE])));
        assert!(index.holds(1, None));
        assert_eq!(index.len(), 3);
    }
}
