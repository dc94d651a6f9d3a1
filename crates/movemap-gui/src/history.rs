//! Undo and redo of anchor edits: whole snapshots of both anchor sets (two
//! maps of ~110 points: small, and exact).

use std::collections::BTreeMap;

use movemap_core::glam::DVec2;

/// Both anchor sets, in their frames' pixels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnchorState {
    /// Reference anchors.
    pub reference_px: BTreeMap<String, DVec2>,
    /// Target anchors.
    pub target_px: BTreeMap<String, DVec2>,
}

/// The undo and redo stacks.
#[derive(Clone, Debug, Default)]
pub struct History {
    undo: Vec<AnchorState>,
    redo: Vec<AnchorState>,
}

impl History {
    /// How many steps are kept.
    pub const LIMIT: usize = 200;

    /// Records `before`, the state an edit starts from (clears redo).
    pub fn record(&mut self, before: AnchorState) {
        if self.undo.last() == Some(&before) {
            return;
        }
        self.undo.push(before);
        if self.undo.len() > Self::LIMIT {
            self.undo.remove(0);
        }
        self.redo.clear();
    }

    /// The state to go back to from `current`, if any.
    pub fn undo(&mut self, current: AnchorState) -> Option<AnchorState> {
        let previous = self.undo.pop()?;
        self.redo.push(current);
        Some(previous)
    }

    /// The state to go forward to from `current`, if any.
    pub fn redo(&mut self, current: AnchorState) -> Option<AnchorState> {
        let next = self.redo.pop()?;
        self.undo.push(current);
        Some(next)
    }

    /// Whether there is something to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is something to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Forgets everything (a new project).
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(x: f64) -> AnchorState {
        AnchorState {
            target_px: BTreeMap::from([("eye_l.00".to_string(), DVec2::new(x, 0.0))]),
            ..AnchorState::default()
        }
    }

    #[test]
    fn undo_and_redo_walk_the_edits_and_a_new_edit_drops_the_redo() {
        let mut h = History::default();
        h.record(state(0.0));
        h.record(state(1.0));
        let current = state(2.0);
        let back = h.undo(current.clone()).expect("undo");
        assert_eq!(back, state(1.0));
        let back = h.undo(back).expect("undo");
        assert_eq!(back, state(0.0));
        assert!(h.undo(back.clone()).is_none());
        let forward = h.redo(back).expect("redo");
        assert_eq!(forward, state(1.0));
        h.record(forward);
        assert!(!h.can_redo());
    }
}
