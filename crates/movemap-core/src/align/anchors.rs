//! Anchor points (paper §3.2): 110 named points in 8 groups placed on the
//! reference's and the target's frontal images; the shared names give the
//! point pairs the RBF transform is fitted to.

use std::collections::BTreeMap;

use glam::DVec2;

use crate::{LengthUnit, MapFrame};

/// The standard groups and their sizes: each eye 16, each brow 16, nose 4,
/// lips 16, face contour 16, neck 10 (110 in all). `_l`/`_r` are the
/// subject's own left and right.
pub const ANCHOR_GROUPS: [(&str, usize); 8] = [
    ("eye_l", 16),
    ("eye_r", 16),
    ("brow_l", 16),
    ("brow_r", 16),
    ("nose", 4),
    ("lips", 16),
    ("face", 16),
    ("neck", 10),
];

/// The 110 standard names, `group.NN` from `00`, in group order.
pub fn standard_anchor_names() -> Vec<String> {
    ANCHOR_GROUPS
        .iter()
        .flat_map(|(group, n)| (0..*n).map(move |k| format!("{group}.{k:02}")))
        .collect()
}

/// The space anchor coordinates are given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnchorSpace {
    /// Model x, y (frontal view), in the mesh's own unit.
    Model,
    /// Pixels of a frontal image of this size (origin top-left, y down).
    Image {
        /// Width and height of the image.
        size_px: [u32; 2],
    },
}

/// Named anchor points in one space.
#[derive(Clone, Debug, PartialEq)]
pub struct AnchorSet {
    /// Model or image space.
    pub space: AnchorSpace,
    /// Unit of model-space coordinates.
    pub unit: LengthUnit,
    /// The points, by name (sorted, so files and fits are deterministic).
    pub points: BTreeMap<String, DVec2>,
}

/// What is wrong with anchors.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnchorError {
    /// A coordinate is NaN or infinite.
    #[error("anchor {0:?} is not finite")]
    NonFinite(String),
    /// An image-space anchor lies outside its image.
    #[error("anchor {name:?} at ({x}, {y}) lies outside the {w}×{h} image")]
    OutsideImage {
        /// The anchor.
        name: String,
        /// Its x.
        x: f64,
        /// Its y.
        y: f64,
        /// Image width.
        w: u32,
        /// Image height.
        h: u32,
    },
    /// Too few names are shared between the two sets.
    #[error("only {found} anchor names are shared between reference and target ({names}); at least {needed} are needed")]
    TooFewShared {
        /// How many are shared.
        found: usize,
        /// How many are needed.
        needed: usize,
        /// The shared names.
        names: String,
    },
    /// The shared anchors of one set lie on a line or coincide.
    #[error("the {which} anchors are degenerate: {detail}")]
    Degenerate {
        /// `reference` or `target`.
        which: &'static str,
        /// What is degenerate.
        detail: String,
    },
}

/// The least number of shared anchors a fit accepts.
pub const MIN_SHARED_ANCHORS: usize = 6;

impl AnchorSet {
    /// Checks finiteness and, in image space, that every point is in the image.
    pub fn validate(&self) -> Result<(), AnchorError> {
        for (name, p) in &self.points {
            if !p.is_finite() {
                return Err(AnchorError::NonFinite(name.clone()));
            }
            if let AnchorSpace::Image { size_px: [w, h] } = self.space {
                if p.x < 0.0 || p.y < 0.0 || p.x > w as f64 || p.y > h as f64 {
                    return Err(AnchorError::OutsideImage {
                        name: name.clone(),
                        x: p.x,
                        y: p.y,
                        w,
                        h,
                    });
                }
            }
        }
        Ok(())
    }

    /// The points in the pixel space of `frame` (model points are converted
    /// from the set's unit into the frame's, where both are known, and
    /// projected with `pixel_from_model`; image points must have the
    /// frame's size).
    pub fn in_pixels(&self, frame: &MapFrame) -> Result<BTreeMap<String, DVec2>, AnchorError> {
        match self.space {
            AnchorSpace::Image { size_px } if size_px == frame.size_px => Ok(self.points.clone()),
            AnchorSpace::Image { size_px } => Err(AnchorError::Degenerate {
                which: "given",
                detail: format!(
                    "image-space anchors for a {}×{} image used with a {}×{} frame",
                    size_px[0], size_px[1], frame.size_px[0], frame.size_px[1]
                ),
            }),
            AnchorSpace::Model => {
                let scale = self.unit.scale_to(frame.unit).unwrap_or(1.0);
                Ok(self
                    .points
                    .iter()
                    .map(|(n, p)| {
                        (
                            n.clone(),
                            frame
                                .pixel_from_model_point((*p * scale).as_vec2())
                                .as_dvec2(),
                        )
                    })
                    .collect())
            }
        }
    }

    /// The points in the model space of `frame`, in its unit (model points
    /// are converted from the set's unit where both are known; image points
    /// are mapped back through `frame`).
    pub fn in_model(&self, frame: &MapFrame) -> BTreeMap<String, DVec2> {
        match self.space {
            AnchorSpace::Model => {
                let scale = self.unit.scale_to(frame.unit).unwrap_or(1.0);
                self.points
                    .iter()
                    .map(|(n, p)| (n.clone(), *p * scale))
                    .collect()
            }
            AnchorSpace::Image { .. } => self
                .points
                .iter()
                .filter_map(|(n, p)| {
                    Some((
                        n.clone(),
                        frame.model_from_pixel_point(p.as_vec2())?.as_dvec2(),
                    ))
                })
                .collect(),
        }
    }
}

/// The anchors two sets share, in name order.
#[derive(Clone, Debug, PartialEq)]
pub struct AnchorPairs {
    /// The shared names.
    pub names: Vec<String>,
    /// The reference's points, one per name.
    pub reference: Vec<DVec2>,
    /// The target's points, one per name.
    pub target: Vec<DVec2>,
}

/// Anchor groups whose points lie inside the face (not on a silhouette,
/// whose place depends on the head's shape and the view).
pub const FEATURE_GROUPS: [&str; 6] = ["eye_l", "eye_r", "brow_l", "brow_r", "nose", "lips"];

impl AnchorPairs {
    /// How much larger the reference's face is than the target's, in
    /// reference pixels per target pixel, from the feature anchors
    /// ([`FEATURE_GROUPS`]; all anchors where fewer than 6 are features):
    /// the geometric mean of two measures of a face's size, the *layout*
    /// (the ratio of the feature anchors' spreads, RMS distance from their
    /// centroid: how far apart eyes, brows, nose and lips lie) and the
    /// *features* (the median over the groups with at least 3 anchors of
    /// each group's own spread ratio: how large each feature is), the layout
    /// alone where no group counts. Faces differ from each other in both, and
    /// not together: on the evaluation people's dev half the layout alone
    /// judged them 0.88–1.28× against their true 0.9–1.1× (an extreme face's
    /// features spread wider than its size), the features alone 0.86–1.24×,
    /// the two together gave the dev half's best rigs
    /// (docs/rig-accuracy-people.md). `None` without 3 anchors that spread
    /// on both faces.
    pub fn face_scale_px(&self) -> Option<f64> {
        let group_of = |name: &String| name.split('.').next().unwrap_or_default().to_string();
        let is_feature = |name: &String| FEATURE_GROUPS.contains(&group_of(name).as_str());
        let features = self.names.iter().filter(|n| is_feature(n)).count();
        let chosen: Vec<usize> = (0..self.names.len())
            .filter(|&i| features < 6 || is_feature(&self.names[i]))
            .collect();
        if chosen.len() < 3 {
            return None;
        }
        let ratio_of = |set: &[usize]| {
            let spread = |points: &[DVec2]| {
                let centroid = set.iter().map(|&i| points[i]).sum::<DVec2>() / set.len() as f64;
                set.iter()
                    .map(|&i| (points[i] - centroid).length_squared())
                    .sum::<f64>()
            };
            let ratio = (spread(&self.reference) / spread(&self.target)).sqrt();
            (ratio.is_finite() && ratio > 0.0).then_some(ratio)
        };
        let layout = ratio_of(&chosen)?;
        if features < 6 {
            return Some(layout);
        }
        let mut per_group: Vec<f64> = FEATURE_GROUPS
            .iter()
            .filter_map(|group| {
                let members: Vec<usize> = chosen
                    .iter()
                    .copied()
                    .filter(|&i| group_of(&self.names[i]) == *group)
                    .collect();
                (members.len() >= 3).then(|| ratio_of(&members)).flatten()
            })
            .collect();
        per_group.sort_by(f64::total_cmp);
        let n = per_group.len();
        if n == 0 {
            return Some(layout);
        }
        let sizes = if n % 2 == 1 {
            per_group[n / 2]
        } else {
            (per_group[n / 2 - 1] * per_group[n / 2]).sqrt()
        };
        Some((layout * sizes).sqrt())
    }

    /// The pairs without those of `group` (names `group.NN`).
    pub fn without_group(&self, group: &str) -> AnchorPairs {
        let prefix = format!("{group}.");
        let keep: Vec<usize> = (0..self.names.len())
            .filter(|&k| !self.names[k].starts_with(&prefix))
            .collect();
        AnchorPairs {
            names: keep.iter().map(|&k| self.names[k].clone()).collect(),
            reference: keep.iter().map(|&k| self.reference[k]).collect(),
            target: keep.iter().map(|&k| self.target[k]).collect(),
        }
    }
}

/// Pairs of points with the same name in `reference` and `target` (both in
/// their own pixel spaces); at least [`MIN_SHARED_ANCHORS`], neither set
/// degenerate.
pub fn shared_pairs(
    reference: &BTreeMap<String, DVec2>,
    target: &BTreeMap<String, DVec2>,
) -> Result<AnchorPairs, AnchorError> {
    let names: Vec<String> = reference
        .keys()
        .filter(|n| target.contains_key(*n))
        .cloned()
        .collect();
    if names.len() < MIN_SHARED_ANCHORS {
        return Err(AnchorError::TooFewShared {
            found: names.len(),
            needed: MIN_SHARED_ANCHORS,
            names: if names.is_empty() {
                "none".into()
            } else {
                names.join(", ")
            },
        });
    }
    let r: Vec<DVec2> = names.iter().map(|n| reference[n]).collect();
    let t: Vec<DVec2> = names.iter().map(|n| target[n]).collect();
    for (which, points) in [("reference", &r), ("target", &t)] {
        if let Some(detail) = degeneracy(&names, points) {
            return Err(AnchorError::Degenerate { which, detail });
        }
    }
    Ok(AnchorPairs {
        names,
        reference: r,
        target: t,
    })
}

fn degeneracy(names: &[String], points: &[DVec2]) -> Option<String> {
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            if (points[i] - points[j]).length() < 1e-9 {
                return Some(format!(
                    "{} and {} are at the same place",
                    names[i], names[j]
                ));
            }
        }
    }
    crate::align::rbf::is_collinear(points, 1e-10).then(|| "all points lie on one line".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_anchors_are_taken_into_the_frames_unit() {
        // A face in decimetres, its anchors given in decimetres, used with
        // the frame of the same face written in metres.
        let frame = MapFrame {
            size_px: [512, 512],
            pixel_from_model: [[2000.0, 0.0, 256.0], [0.0, -2000.0, 256.0]],
            unit: LengthUnit::Metre,
        };
        let set = |unit, x: f64| AnchorSet {
            space: AnchorSpace::Model,
            unit,
            points: [("lips.00".to_string(), DVec2::new(x, -x))].into(),
        };
        let in_dm = set(LengthUnit::Decimetre, 0.5)
            .in_pixels(&frame)
            .expect("pixels");
        let in_m = set(LengthUnit::Metre, 0.05)
            .in_pixels(&frame)
            .expect("pixels");
        assert!(
            (in_dm["lips.00"] - in_m["lips.00"]).length() < 1e-4,
            "{in_dm:?} {in_m:?}"
        );
        assert!((in_dm["lips.00"] - DVec2::new(356.0, 356.0)).length() < 1e-4);
        let model = set(LengthUnit::Decimetre, 0.5).in_model(&frame);
        assert!((model["lips.00"] - DVec2::new(0.05, -0.05)).length() < 1e-12);
        // An unknown unit on either side: taken as it is.
        let unknown = set(LengthUnit::Unknown, 0.05)
            .in_pixels(&frame)
            .expect("pixels");
        assert!((unknown["lips.00"] - in_m["lips.00"]).length() < 1e-4);
    }

    #[test]
    fn there_are_110_standard_names() {
        let names = standard_anchor_names();
        assert_eq!(names.len(), 110);
        assert_eq!(names[0], "eye_l.00");
        assert_eq!(names[109], "neck.09");
    }

    #[test]
    fn pairs_need_six_shared_points_off_a_line() {
        let set = |pts: &[(&str, f64, f64)]| -> BTreeMap<String, DVec2> {
            pts.iter()
                .map(|(n, x, y)| (n.to_string(), DVec2::new(*x, *y)))
                .collect()
        };
        let a = set(&[
            ("a", 0.0, 0.0),
            ("b", 1.0, 0.0),
            ("c", 0.0, 1.0),
            ("d", 1.0, 1.0),
            ("e", 2.0, 0.5),
            ("f", 0.5, 2.0),
            ("x", 9.0, 9.0),
        ]);
        let b = set(&[
            ("a", 0.0, 0.0),
            ("b", 1.0, 0.0),
            ("c", 0.0, 1.0),
            ("d", 1.0, 1.0),
            ("e", 2.0, 0.5),
            ("f", 0.5, 2.0),
            ("y", 9.0, 9.0),
        ]);
        let pairs = shared_pairs(&a, &b).expect("pairs");
        assert_eq!(pairs.names.len(), 6);
        let few = set(&[("a", 0.0, 0.0), ("b", 1.0, 0.0)]);
        assert!(matches!(
            shared_pairs(&a, &few),
            Err(AnchorError::TooFewShared { found: 2, .. })
        ));
        let line = set(&[
            ("a", 0.0, 0.0),
            ("b", 1.0, 0.0),
            ("c", 2.0, 0.0),
            ("d", 3.0, 0.0),
            ("e", 4.0, 0.0),
            ("f", 5.0, 0.0),
        ]);
        assert!(matches!(
            shared_pairs(&line, &a),
            Err(AnchorError::Degenerate {
                which: "reference",
                ..
            })
        ));
    }

    #[test]
    fn face_scale_is_the_feature_anchors_spread() {
        let names = [
            "eye_l.00", "eye_l.01", "eye_r.00", "eye_r.01", "nose.00", "lips.00",
        ];
        let feature = [
            DVec2::new(10.0, 0.0),
            DVec2::new(20.0, 5.0),
            DVec2::new(-10.0, 0.0),
            DVec2::new(-20.0, 5.0),
            DVec2::new(0.0, -10.0),
            DVec2::new(0.0, -25.0),
        ];
        // The target's face half the reference's, moved; its contour far off
        // (a silhouette of another convention): the features decide.
        let mut pairs = AnchorPairs {
            names: names.iter().map(|n| n.to_string()).collect(),
            reference: feature.to_vec(),
            target: feature
                .iter()
                .map(|p| *p * 0.5 + DVec2::new(7.0, -3.0))
                .collect(),
        };
        let scale = pairs.face_scale_px().expect("scale");
        assert!((scale - 2.0).abs() < 1e-12, "{scale}");
        pairs.names.push("face.00".into());
        pairs.reference.push(DVec2::new(100.0, 0.0));
        pairs.target.push(DVec2::new(300.0, 0.0));
        assert_eq!(pairs.face_scale_px(), Some(scale));
        // Fewer than 6 features: all anchors count.
        let few = pairs.without_group("lips");
        let all = few.face_scale_px().expect("scale");
        assert!(all < 1.0, "the contour dominates: {all}");
        // Anchors that do not spread: none.
        let flat = AnchorPairs {
            names: vec!["nose.00".into(); 3],
            reference: vec![DVec2::ONE; 3],
            target: vec![DVec2::ONE; 3],
        };
        assert_eq!(flat.face_scale_px(), None);
    }

    #[test]
    fn face_scale_weighs_the_features_own_sizes_with_their_layout() {
        // Two eyes of three anchors each, as large on both faces, but twice
        // as far apart on the reference: the layout says 2×, the features
        // 1×, the scale their geometric mean.
        let eye = [
            DVec2::new(1.0, 0.0),
            DVec2::new(-1.0, 0.0),
            DVec2::new(0.0, 1.0),
        ];
        let face = |apart: f64| -> Vec<DVec2> {
            eye.iter()
                .map(|p| *p + DVec2::new(apart, 0.0))
                .chain(eye.iter().map(|p| *p - DVec2::new(apart, 0.0)))
                .collect()
        };
        let names: Vec<String> = ["eye_l.00", "eye_l.01", "eye_l.02"]
            .into_iter()
            .chain(["eye_r.00", "eye_r.01", "eye_r.02"])
            .map(String::from)
            .collect();
        let pairs = AnchorPairs {
            names,
            reference: face(20.0),
            target: face(10.0),
        };
        let spread = |points: &[DVec2]| {
            let c = points.iter().copied().sum::<DVec2>() / points.len() as f64;
            points
                .iter()
                .map(|p| (*p - c).length_squared())
                .sum::<f64>()
        };
        let layout = (spread(&pairs.reference) / spread(&pairs.target)).sqrt();
        assert!((layout - 2.0).abs() < 0.01, "{layout}");
        let scale = pairs.face_scale_px().expect("scale");
        assert!((scale - layout.sqrt()).abs() < 1e-12, "{scale} vs {layout}");
        // Features half as large as well: 2× both ways.
        let halved = AnchorPairs {
            target: pairs.reference.iter().map(|p| *p * 0.5).collect(),
            ..pairs.clone()
        };
        let both = halved.face_scale_px().expect("scale");
        assert!((both - 2.0).abs() < 1e-12, "{both}");
    }
}
