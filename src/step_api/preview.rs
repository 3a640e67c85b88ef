//! The reference preview a step reads: `y_d(k) .. y_d(k + r)`, constant, shared by the
//! lanes, or one per lane.

use crate::error::{Error, Result};

/// The reference preview of one step: `y_d(k), ..., y_d(k + r)` (what the law needs:
/// `xi_d(k)` and `y_d(k + r)`); longer previews are allowed, extra samples ignored.
#[derive(Debug, Clone, Copy)]
pub enum Preview<'a> {
    /// A constant reference.
    Constant(f64),
    /// One preview for every lane.
    Shared(&'a [f64]),
    /// One preview per lane: lane `l`'s is `samples[l * stride .. l * stride + stride]`.
    PerLane {
        /// Row-major `(lanes, stride)`.
        samples: &'a [f64],
        /// Samples per lane (`>= r + 1`).
        stride: usize,
    },
}

impl Preview<'_> {
    /// `y_d(k + j)` of lane `lane`.
    #[inline(always)]
    pub(super) fn at(&self, lane: usize, j: usize) -> f64 {
        match *self {
            Preview::Constant(v) => v,
            Preview::Shared(s) => s[j],
            Preview::PerLane { samples, stride } => samples[lane * stride + j],
        }
    }

    /// Checks the preview has `r + 1` finite samples per lane.
    pub(super) fn validate(&self, lanes: usize, r: usize) -> Result<()> {
        let short = |got: usize| Error::Length {
            name: "reference".to_owned(),
            expected: format!(
                "the law needs the preview y_d(k) .. y_d(k + r), r + 1 = {} samples",
                r + 1
            ),
            got,
        };
        match *self {
            Preview::Constant(v) => crate::error::finite("reference", v).map(|_| ()),
            Preview::Shared(s) if s.len() <= r => Err(short(s.len())),
            Preview::Shared(s) => crate::error::all_finite("reference", &s[..=r]),
            Preview::PerLane { stride, .. } if stride <= r => Err(short(stride)),
            Preview::PerLane { samples, stride } => {
                if samples.len() != lanes * stride {
                    return Err(Error::Length {
                        name: "reference".to_owned(),
                        expected: format!("one preview row per lane ({lanes} rows of {stride})"),
                        got: samples.len() / stride.max(1),
                    });
                }
                (0..lanes).try_for_each(|l| {
                    crate::error::all_finite("reference", &samples[l * stride..l * stride + r + 1])
                })
            }
        }
    }
}
