//! Lookup tables: 1-D linear and 2-D bilinear interpolation over strictly increasing axes.
//!
//! Outside the grid the value is held at the nearest edge (clamped), never extrapolated: the model
//! keeps operating points inside component limits itself, and a clamp cannot create NaN or runaway
//! values. Lookups do not allocate.

/// A strictly increasing, finite axis.
///
/// Cell search is O(1): a uniform bucket grid over the axis stores, per bucket, the cell holding
/// the bucket's start; at most a few steps then reach the exact cell, so results are identical to a
/// binary search.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    points: Vec<f64>,
    buckets: Vec<u32>,
    inv_bucket_width: f64,
    /// 1/step when the points are evenly spaced (to 1e-12 relative), else 0.
    inv_uniform_step: f64,
}

const BUCKETS_PER_POINT: usize = 4;

/// Why an axis was rejected.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisError {
    TooShort(usize),
    NotFinite(usize, f64),
    NotIncreasing(usize, f64, f64),
}

impl std::fmt::Display for AxisError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisError::TooShort(n) => write!(f, "axis needs at least 2 points, has {n}"),
            AxisError::NotFinite(i, v) => write!(f, "axis point {i} is not finite ({v})"),
            AxisError::NotIncreasing(i, a, b) => {
                write!(
                    f,
                    "axis is not strictly increasing at point {i} ({a} then {b})"
                )
            }
        }
    }
}

impl Axis {
    /// Builds an axis, checking that it is finite and strictly increasing.
    pub fn new(points: Vec<f64>) -> Result<Self, AxisError> {
        if points.len() < 2 {
            return Err(AxisError::TooShort(points.len()));
        }
        for (i, &p) in points.iter().enumerate() {
            if !p.is_finite() {
                return Err(AxisError::NotFinite(i, p));
            }
            if i > 0 && p <= points[i - 1] {
                return Err(AxisError::NotIncreasing(i, points[i - 1], p));
            }
        }
        let n = points.len();
        let nb = n * BUCKETS_PER_POINT;
        let width = (points[n - 1] - points[0]) / nb as f64;
        let mut buckets = Vec::with_capacity(nb + 1);
        let mut i = 0usize;
        for k in 0..=nb {
            let x = points[0] + k as f64 * width;
            while i + 2 < n && points[i + 1] <= x {
                i += 1;
            }
            buckets.push(i as u32);
        }
        let step = (points[n - 1] - points[0]) / (n - 1) as f64;
        let uniform = points.iter().enumerate().all(|(i, &p)| {
            (p - (points[0] + i as f64 * step)).abs() <= 1e-12 * step.abs().max(p.abs())
        });
        Ok(Axis {
            points,
            buckets,
            inv_bucket_width: 1.0 / width,
            inv_uniform_step: if uniform { 1.0 / step } else { 0.0 },
        })
    }

    pub fn points(&self) -> &[f64] {
        &self.points
    }

    pub fn first(&self) -> f64 {
        self.points[0]
    }

    pub fn last(&self) -> f64 {
        self.points[self.points.len() - 1]
    }

    /// Cell index `i` and fraction `f` in [0, 1] so that
    /// x ≈ p\[i\] + f·(p\[i+1\] − p\[i\]), clamped. NaN maps to the first point.
    #[inline(always)]
    pub fn locate(&self, x: f64) -> (usize, f64) {
        let p = &self.points[..];
        let n = p.len();
        if x.is_nan() || x <= p[0] {
            return (0, 0.0);
        }
        if x >= p[n - 1] {
            return (n - 2, 1.0);
        }
        let uniform = self.inv_uniform_step > 0.0;
        let t = (x - p[0])
            * if uniform {
                self.inv_uniform_step
            } else {
                self.inv_bucket_width
            };
        // SAFETY: p[0] < x < p[n-1] here, so 0 < t < (number of cells or buckets), finite.
        let k: usize = unsafe { t.to_int_unchecked() };
        let mut i = if uniform {
            k.min(n - 2)
        } else {
            // SAFETY: the index is clamped to the bucket table, which `new` fills.
            unsafe { *self.buckets.get_unchecked(k.min(self.buckets.len() - 1)) as usize }
        };
        // SAFETY (both loops and the fraction): i ≤ n − 2 throughout. The first loop only
        // decreases i; the second stops at the latest at i = n − 2 because x < p[n − 1].
        unsafe {
            // The bucket start may round just past x; step back, then forward to the cell holding x.
            while i > 0 && *p.get_unchecked(i) > x {
                i -= 1;
            }
            while *p.get_unchecked(i + 1) <= x {
                i += 1;
            }
            let (a, b) = (*p.get_unchecked(i), *p.get_unchecked(i + 1));
            (i, (x - a) / (b - a))
        }
    }
}

/// y = f(x) by linear interpolation, clamped at the ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1 {
    x: Axis,
    y: Vec<f64>,
}

impl Table1 {
    /// `y.len()` must equal the axis length (checked by the loader; panics otherwise).
    pub fn new(x: Axis, y: Vec<f64>) -> Self {
        assert_eq!(
            x.points.len(),
            y.len(),
            "Table1: axis and values differ in length"
        );
        Table1 { x, y }
    }

    pub fn axis(&self) -> &Axis {
        &self.x
    }

    pub fn values(&self) -> &[f64] {
        &self.y
    }

    #[inline(always)]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, f) = self.x.locate(x);
        // SAFETY: `locate` returns i ≤ len − 2 and `new` checks that y matches the axis.
        let (a, b) = unsafe { (*self.y.get_unchecked(i), *self.y.get_unchecked(i + 1)) };
        a + f * (b - a)
    }
}

/// z = f(x, y) by bilinear interpolation on a rectangular grid, clamped at the edges.
/// Values are stored row-major: row = x index, column = y index.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2 {
    x: Axis,
    y: Axis,
    z: Vec<f64>,
}

impl Table2 {
    /// `z.len()` must equal `x.len() * y.len()` (checked by the loader; panics otherwise).
    pub fn new(x: Axis, y: Axis, z: Vec<f64>) -> Self {
        assert_eq!(
            x.points.len() * y.points.len(),
            z.len(),
            "Table2: grid size mismatch"
        );
        Table2 { x, y, z }
    }

    pub fn x_axis(&self) -> &Axis {
        &self.x
    }

    pub fn y_axis(&self) -> &Axis {
        &self.y
    }

    pub fn values(&self) -> &[f64] {
        &self.z
    }

    /// The value at grid node (ix, iy).
    pub fn at(&self, ix: usize, iy: usize) -> f64 {
        self.z[ix * self.y.points.len() + iy]
    }

    #[inline(always)]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        self.eval_located(self.x.locate(x), y)
    }

    /// [`Self::eval`] with x already located on the x axis (`x_axis().locate(x)`): a caller
    /// that evaluates many y at one x finds its cell once. Same result as `eval`.
    #[inline(always)]
    pub fn eval_located(&self, (i, fx): (usize, f64), y: f64) -> f64 {
        let i = i.min(self.x.points.len() - 2);
        let (j, fy) = self.y.locate(y);
        let ny = self.y.points.len();
        // SAFETY: i ≤ nx − 2 and j ≤ ny − 2 (`locate`), and `new` checks z has nx·ny values.
        let (z00, z01, z10, z11) = unsafe {
            let r0 = i * ny + j;
            let r1 = r0 + ny;
            (
                *self.z.get_unchecked(r0),
                *self.z.get_unchecked(r0 + 1),
                *self.z.get_unchecked(r1),
                *self.z.get_unchecked(r1 + 1),
            )
        };
        let a = z00 + fy * (z01 - z00);
        let b = z10 + fy * (z11 - z10);
        a + fx * (b - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_rejects_bad_points() {
        assert_eq!(Axis::new(vec![1.0]), Err(AxisError::TooShort(1)));
        assert!(matches!(
            Axis::new(vec![1.0, f64::NAN]),
            Err(AxisError::NotFinite(1, _))
        ));
        assert_eq!(
            Axis::new(vec![1.0, 2.0, 2.0]),
            Err(AxisError::NotIncreasing(2, 2.0, 2.0))
        );
    }

    #[test]
    fn locate_matches_binary_search_on_irregular_axes() {
        let axes = [
            vec![0.0, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0],
            vec![-305.0, -275.0, -5.0, 0.0, 5.0, 35.0, 305.0],
            vec![0.0, 1e-6, 2e-6, 1000.0],
            vec![1.0, 2.0],
        ];
        for pts in axes {
            let a = Axis::new(pts.clone()).unwrap();
            let (lo, hi) = (pts[0], pts[pts.len() - 1]);
            for k in 0..=20_000 {
                let x = lo + (hi - lo) * k as f64 / 20_000.0;
                let (i, f) = a.locate(x);
                let expect = if x <= lo {
                    (0, 0.0)
                } else if x >= hi {
                    (pts.len() - 2, 1.0)
                } else {
                    let j = pts.partition_point(|&q| q <= x) - 1;
                    (j, (x - pts[j]) / (pts[j + 1] - pts[j]))
                };
                assert_eq!((i, f), expect, "x = {x} on {pts:?}");
            }
            for &p in &pts {
                let (i, f) = a.locate(p);
                assert!(pts[i] <= p && (f - (p - pts[i]) / (pts[i + 1] - pts[i])).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn table1_interpolates_and_clamps() {
        let t = Table1::new(
            Axis::new(vec![0.0, 1.0, 3.0]).unwrap(),
            vec![0.0, 10.0, 30.0],
        );
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(9.0), 30.0);
        assert_eq!(t.eval(f64::NAN), 0.0);
        assert_eq!(t.eval(3.0), 30.0);
    }

    #[test]
    fn table2_is_bilinear() {
        // z = 2x + 3y + xy is reproduced exactly by bilinear interpolation inside each cell.
        let xs = vec![0.0, 1.0, 2.0];
        let ys = vec![0.0, 2.0, 5.0];
        let mut z = Vec::new();
        for &x in &xs {
            for &y in &ys {
                z.push(2.0 * x + 3.0 * y + x * y);
            }
        }
        let t = Table2::new(Axis::new(xs).unwrap(), Axis::new(ys).unwrap(), z);
        let f = |x: f64, y: f64| 2.0 * x + 3.0 * y + x * y;
        for &(x, y) in &[(0.5, 1.0), (1.5, 3.5), (1.0, 2.0), (0.25, 4.9)] {
            assert!((t.eval(x, y) - f(x, y)).abs() < 1e-12, "({x},{y})");
        }
        assert_eq!(t.eval(-5.0, -5.0), f(0.0, 0.0));
        assert_eq!(t.eval(10.0, 10.0), f(2.0, 5.0));
    }
}
