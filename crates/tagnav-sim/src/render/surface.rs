//! Surface ids: what a pixel's centre sample hit, kept per pixel by the first pass.
//!
//! One `u16` per pixel: the background, the floor, face `k` of the world (walls and
//! obstacles, in [`World::faces`](crate::World::faces) order) or tag `k` (in the order the
//! renderer was given them). Two placeholders above every tag id mark pixels that half-rate
//! shading fills in a later sweep; no pixel keeps one once its pass is done.

/// The surface a sample hit (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(transparent)]
pub(crate) struct SurfaceId(u16);

/// First id of the faces: `FIRST_FACE + k` is face `k`.
const FIRST_FACE: u16 = 2;
/// First id of the tags: `FIRST_TAG + k` is tag `k` (a world has at most 998 faces).
const FIRST_TAG: u16 = 1000;

impl SurfaceId {
    /// Nothing in the room: the far background above the walls.
    pub(crate) const BACKGROUND: Self = Self(0);
    /// The floor plane `z = 0`.
    pub(crate) const FLOOR: Self = Self(1);
    /// Placeholder of a pixel that half-rate shading fills in a second sweep (no world has
    /// 64,000 tags).
    pub(crate) const PENDING: Self = Self(u16::MAX);
    /// Placeholder of a second-row pixel that the vectorized first sweep leaves to the full
    /// test.
    pub(crate) const UNDECIDED: Self = Self(u16::MAX - 1);

    /// Face `k` of the world.
    #[inline(always)]
    pub(crate) fn face(k: usize) -> Self {
        Self(FIRST_FACE + k as u16)
    }

    /// Tag `k`.
    #[inline(always)]
    pub(crate) fn tag(k: usize) -> Self {
        Self(FIRST_TAG + k as u16)
    }

    /// Whether this is a tag, or one of the placeholders (which lie above every tag id;
    /// the passes that can meet one test for it apart).
    #[inline(always)]
    pub(crate) fn is_tag(self) -> bool {
        self.0 >= FIRST_TAG
    }

    /// Whether this is a face of a wall or an obstacle.
    #[inline(always)]
    pub(crate) fn is_face(self) -> bool {
        (FIRST_FACE..FIRST_TAG).contains(&self.0)
    }

    /// The face index of a face id (meaningless for other ids).
    #[inline(always)]
    pub(crate) fn face_index(self) -> usize {
        usize::from(self.0.wrapping_sub(FIRST_FACE))
    }

    /// The tag index of a tag id; other ids give indices past any world's tags.
    #[inline(always)]
    pub(crate) fn tag_index(self) -> usize {
        usize::from(self.0.wrapping_sub(FIRST_TAG))
    }

    /// The bits, for the supersampling pass's vectorized "differs from a neighbour" test
    /// (`a ^ b` is zero exactly when the ids are equal).
    #[inline(always)]
    pub(crate) fn bits(self) -> u16 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_are_disjoint() {
        for id in [SurfaceId::BACKGROUND, SurfaceId::FLOOR] {
            assert!(!id.is_face() && !id.is_tag());
        }
        assert!(SurfaceId::face(0).is_face() && !SurfaceId::face(997).is_tag());
        assert!(SurfaceId::tag(0).is_tag() && !SurfaceId::tag(0).is_face());
        assert_eq!(SurfaceId::face(7).face_index(), 7);
        assert_eq!(SurfaceId::tag(12).tag_index(), 12);
        assert!(SurfaceId::PENDING.is_tag() && SurfaceId::UNDECIDED.is_tag());
        assert_ne!(SurfaceId::tag(3000), SurfaceId::PENDING);
    }
}
