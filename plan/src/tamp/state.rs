//! Symbolic states (thesis §2.2.1): each object at a significant pose, or in the gripper.

/// An object/pose pair c = <o, l>: object `object` at significant pose (location) `location`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pair {
    /// Object index.
    pub object: u32,
    /// Location index.
    pub location: u32,
}

/// A symbolic state: the location of every object and the pick action holding one, if any.
/// A held object keeps the location it was picked from (the place actions that may follow
/// are those of that pick), but is not there: no pair of it holds.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymState {
    /// Location of each object.
    pub at: Vec<u32>,
    /// (object, pick action) while an object is held.
    pub held: Option<(u32, u32)>,
}

impl SymState {
    /// Whether the pair holds: the object is at that location and not held.
    pub fn holds(&self, c: Pair) -> bool {
        self.at.get(c.object as usize) == Some(&c.location)
            && self.held.is_none_or(|(o, _)| o != c.object)
    }

    /// The pairs that hold.
    pub fn pairs(&self) -> impl Iterator<Item = Pair> + '_ {
        self.at
            .iter()
            .enumerate()
            .map(|(o, &l)| Pair {
                object: o as u32,
                location: l,
            })
            .filter(|c| self.holds(*c))
    }

    /// Whether an object other than the held one stands at `location`.
    pub fn occupied(&self, location: u32) -> bool {
        self.pairs().any(|c| c.location == location)
    }
}
