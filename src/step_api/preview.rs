//! The reference preview a step reads: `y_d(k) .. y_d(k + r)`, constant, shared by the
//! lanes, or one per lane; and the one rule that says which a batch's array is.

use crate::error::{shape_text, Error, Result};

/// The reference preview of one step: `y_d(k), ..., y_d(k + r)` (what the law needs:
/// `xi_d(k)` and `y_d(k + r)`); longer previews are allowed, extra samples ignored.
#[derive(Debug, Clone, Copy)]
pub enum Preview<'a> {
    /// A constant reference.
    Constant(f64),
    /// One preview for every lane.
    Shared(&'a [f64]),
    /// One constant reference per lane: lane `l`'s is `values[l]`.
    PerLaneConstant(&'a [f64]),
    /// One preview per lane: lane `l`'s is `samples[l * stride .. l * stride + stride]`.
    PerLane {
        /// Row-major `(lanes, stride)`.
        samples: &'a [f64],
        /// Samples per lane (`>= r + 1`).
        stride: usize,
    },
}

impl<'a> Preview<'a> {
    /// What a batch's `reference` array of `shape` (its values `samples`, row-major) means
    /// for `lanes` lanes of relative degree `r`. The rule reads no shape two ways: one
    /// preview shared by every lane is `(r + 1,)` or `(1, >= r + 1)`, one value per lane
    /// `(lanes, 1)` (a constant each) or `(lanes, >= r + 1)` (a preview each); a 0-d array
    /// or `(1, 1)` is a constant. Anything else, and `(r + 1,)` when `lanes = r + 1 > 1`
    /// (a preview, or a constant per lane?), is an error naming both readings: a 1-D array
    /// of one setpoint per lane was read as a preview before.
    pub fn of_batch(samples: &'a [f64], shape: &[usize], lanes: usize, r: usize) -> Result<Self> {
        let ambiguous = lanes > 1 && lanes == r + 1;
        let preview = match *shape {
            [] | [1, 1] => Some(Preview::Constant(samples[0])),
            [n] if n == r + 1 && !ambiguous => Some(Preview::Shared(samples)),
            [1, n] if n > r => Some(Preview::Shared(samples)),
            [l, 1] if l == lanes => Some(Preview::PerLaneConstant(samples)),
            [l, n] if l == lanes && n > r => Some(Preview::PerLane { samples, stride: n }),
            _ => None,
        };
        preview.ok_or_else(|| {
            let read_as = match *shape {
                [n] if n == lanes => {
                    format!(": one value per lane or one preview of {n} samples? Give ({lanes}, 1) or (1, {n})")
                }
                _ => String::new(),
            };
            Error::Invalid {
                name: "reference".to_owned(),
                allowed: format!(
                    "a float, one preview y_d(k) .. y_d(k + r) for every lane of shape ({},) or \
                     (1, >= {}), or one value per lane: ({lanes}, 1) (a constant each) or \
                     ({lanes}, >= {}) (a preview each)",
                    r + 1,
                    r + 1,
                    r + 1
                ),
                got: format!("an array of shape {}{read_as}", shape_text(shape)),
            }
        })
    }

    /// `y_d(k + j)` of lane `lane`.
    #[inline(always)]
    pub(super) fn at(&self, lane: usize, j: usize) -> f64 {
        match *self {
            Preview::Constant(v) => v,
            Preview::Shared(s) => s[j],
            Preview::PerLaneConstant(s) => s[lane],
            Preview::PerLane { samples, stride } => samples[lane * stride + j],
        }
    }

    /// The same preview for every lane (read once per step, not per lane).
    pub(super) fn is_shared(&self) -> bool {
        matches!(self, Preview::Constant(_) | Preview::Shared(_))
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
        let rows = |got: usize, what: &str| Error::Length {
            name: "reference".to_owned(),
            expected: format!("one {what} per lane ({lanes})"),
            got,
        };
        match *self {
            Preview::Constant(v) => crate::error::finite("reference", v).map(|_| ()),
            Preview::Shared(s) if s.len() <= r => Err(short(s.len())),
            Preview::Shared(s) => crate::error::all_finite("reference", &s[..=r]),
            Preview::PerLaneConstant(s) if s.len() != lanes => Err(rows(s.len(), "value")),
            Preview::PerLaneConstant(s) => crate::error::all_finite("reference", s),
            Preview::PerLane { stride, .. } if stride <= r => Err(short(stride)),
            Preview::PerLane { samples, stride } => {
                if samples.len() != lanes * stride {
                    return Err(rows(samples.len() / stride, "preview row"));
                }
                (0..lanes).try_for_each(|l| {
                    crate::error::all_finite("reference", &samples[l * stride..l * stride + r + 1])
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every 1-D and 2-D shape up to 6 x 6, for 1 to 6 lanes and r = 1 to 3: what the rule
    /// accepts is exactly the readings written out one by one, and every other shape is
    /// an error naming `reference`.
    #[test]
    fn no_batch_reference_shape_is_read_two_ways() {
        let samples: Vec<f64> = (0..36).map(f64::from).collect();
        for lanes in 1..=6 {
            for r in 1..=3 {
                let mut shapes: Vec<Vec<usize>> = vec![vec![]];
                shapes.extend((1..=6).map(|n| vec![n]));
                shapes.extend((1..=6).flat_map(|a| (1..=6).map(move |b| vec![a, b])));
                for shape in shapes {
                    let data = &samples[..shape.iter().product::<usize>()];
                    let got = Preview::of_batch(data, &shape, lanes, r);
                    let want = match shape[..] {
                        [] | [1, 1] => "constant",
                        [n] if n == r + 1 && !(lanes > 1 && lanes == r + 1) => "shared",
                        [1, n] if n > r => "shared",
                        [l, 1] if l == lanes => "per lane constant",
                        [l, n] if l == lanes && n > r => "per lane",
                        _ => "error",
                    };
                    let read = match &got {
                        Ok(Preview::Constant(_)) => "constant",
                        Ok(Preview::Shared(_)) => "shared",
                        Ok(Preview::PerLaneConstant(_)) => "per lane constant",
                        Ok(Preview::PerLane { .. }) => "per lane",
                        Err(Error::Invalid { name, .. }) if name == "reference" => "error",
                        Err(e) => panic!("{e}"),
                    };
                    assert_eq!(read, want, "shape {shape:?}, {lanes} lanes, r = {r}");
                    if let Ok(p) = got {
                        assert!(p.validate(lanes, r).is_ok(), "{shape:?}");
                        // Lane l reads what the shape means for it: the constant, the
                        // shared row, its own value or its own row.
                        let cols = if shape.len() == 2 { shape[1] } else { 1 };
                        for lane in 0..lanes {
                            for j in 0..=r {
                                let want = match want {
                                    "constant" => data[0],
                                    "shared" => data[j],
                                    "per lane constant" => data[lane],
                                    _ => data[lane * cols + j],
                                };
                                assert_eq!(p.at(lane, j), want, "{shape:?} lane {lane} j {j}");
                            }
                        }
                    }
                }
            }
        }
    }
}
