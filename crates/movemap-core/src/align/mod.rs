//! Map-to-model alignment (paper §3, process 2): anchor points on the
//! reference's and the target's frontal images, placed by the rule (4
//! extreme points, then guide lines that split the angles at their crossing
//! into quarters), and the radial basis function transform
//! W(p) = M p + b + Σ aᵢ g(|p − pᵢ|) they define, which warps the maps onto
//! the target. One concept a file: [`anchors`] (sets, the 110 standard names,
//! pairing), [`guides`] (the placement rule), [`placement`] (the rule applied
//! to all groups from 68 landmarks and silhouettes), [`rbf`] (the transform),
//! [`warp`] (backward warp of maps and images, vector transport, blend) and
//! [`mouth`] (the mouth line added to the anchors of the surface lookup) and
//! [`fold`] (whether a warp folds or mirrors inside the anchors) and [`pose`]
//! (how far the target's head is turned from the reference's), with the
//! 68 iBUG landmarks' facts in [`ibug68`].

pub mod anchors;
pub mod fold;
pub mod guides;
pub mod ibug68;
pub mod mouth;
pub mod placement;
pub mod pose;
pub mod rbf;
pub mod warp;
