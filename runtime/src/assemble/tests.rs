use super::*;
use crate::potential::{Axis, CoefficientError, TermInfo};
use crate::signed_sum::RunShape;

/// A face's slot over corners at node offsets `r00, r10, r01, r11` (one step along the
/// last axis is one place): `∂_0` or `∂_1` with spacing 1.
fn face_slot(axis: usize, corners: [isize; 4]) -> SlotPlan<f64> {
    let w = if axis == 0 {
        [-0.5, 0.5, -0.5, 0.5]
    } else {
        [-0.5, -0.5, 0.5, 0.5]
    };
    let points: Vec<(isize, f64)> = corners.into_iter().zip(w).collect();
    let points = SignedSum::factorise(&points);
    SlotPlan {
        key: SlotAt::D1(axis),
        taps: points.map(|&offset| Tap { offset }),
        points: PlannedSum::new(points, node_offset),
    }
}

/// An evaluation reading `body`, slots of the orders `orders`.
fn eval_of(body: Vec<usize>, orders: SlotOrders) -> BatchEval {
    let mut order: Vec<(usize, usize)> = body.iter().enumerate().map(|(k, &s)| (s, k)).collect();
    order.sort();
    BatchEval {
        rest: body.clone(),
        body,
        order,
        cache_at: 0,
        cache_rows: 0,
        fresh: true,
        orders,
        linear: false,
    }
}

/// An evaluation reading first derivatives `body`.
fn eval(body: Vec<usize>) -> BatchEval {
    eval_of(body, SlotOrders::FIRST)
}

/// Terms of a sheet for the gathers of plans: stretch-like, reading `∂_j r` (edges), and
/// bending-like, reading `∂²_j r` (nodes). Only their reads matter here; no kernel runs.
struct SheetReads(&'static [TermInfo]);

const J: Axis = Axis::Index(0);
static EDGES: TermInfo = TermInfo::reading(&[Slot::D1(J)], 1, 0);
static BENDS: TermInfo = TermInfo::reading(&[Slot::D2(J, J)], 1, 0);
static EDGES_AND_BENDS: [TermInfo; 2] = [EDGES, BENDS];

impl<T: Real, const M: usize, const N: usize> Potential<T, M, N> for SheetReads {
    fn name(&self) -> &'static str {
        "sheet reads"
    }
    fn terms(&self) -> &'static [TermInfo] {
        self.0
    }
    fn term_density(&self, _: usize, _: &[usize], _: &Jet<T, M, N>, _: &Jet<T, M, N>) -> T {
        T::ZERO
    }
    fn term_flux(
        &self,
        _: usize,
        _: &[usize],
        _: &Jet<T, M, N>,
        _: &Jet<T, M, N>,
        _: &mut Flux<T, M, N>,
    ) -> T {
        T::ZERO
    }
    fn euler_lagrange(&self) -> &'static str {
        ""
    }
    fn euler_lagrange_latex(&self) -> &'static str {
        ""
    }
    fn check_coefficients(&self) -> std::result::Result<(), CoefficientError> {
        Ok(())
    }
}

/// On a sheet the gather reads the last axis's edges and second differences at
/// consecutive places of one ring row, through one pointer: in a plan of its own and in
/// a fused pass of several potentials alike (whose sources lie in different rings). The
/// built-ins' shear joins the edges' run as two more edge-like groups only where its
/// face slots are paired in a block kernel, which these terms have not.
#[test]
fn a_sheets_gather_reads_its_last_axis_at_consecutive_places() {
    let grid = Grid::<f64, 2>::from_box_cells([0.0; 2], [1.0, 0.7], [11, 8]).unwrap();
    let rest: Vec<[f64; 3]> = (0..grid.len())
        .map(|i| {
            let q = grid.q(i);
            [q[0], q[1], 0.1 * q[0] * q[1]]
        })
        .collect();
    // Both axes' edges, then both axes' second differences: the last axis's of each at
    // consecutive places (bit 1).
    let (edges, bends) = ((1, 1, 2, false, 0b10), (2, 2, 2, true, 0b10));
    let want = [Some((RunShape::of(edges), Some(RunShape::of(bends))))];
    let kernels = Pointwise(SheetReads(&EDGES_AND_BENDS));
    let plan = Plan::<f64, 2, 3>::new(&grid, &kernels, Quadrature::Reference).unwrap();
    assert_eq!(plan.gather.run_shapes(), want);
    // The same terms as two potentials, fused.
    let parts = [&EDGES, &BENDS]
        .map(|t| Assembly::new(&grid, SheetReads(std::slice::from_ref(t)), &rest).unwrap());
    let fused = Fused::new(&parts).expect("two potentials fuse");
    let gather = fused.gather.expect("the first potential gathers");
    assert_eq!(gather.run_shapes(), want);
}

/// Blocks of rows (components, slots, evaluations) lie `BLOCK_SKEW` bytes past a page
/// multiple apart whatever the row length, band and scalar, at less than a page of memory
/// more than their places.
#[test]
fn blocks_of_rows_lie_off_page_multiples() {
    for scalar_bytes in [4, 8] {
        for padded_row in [66, 258, 512, 1000, 1026] {
            for band in [1, 7, 8] {
                let lay = Layout {
                    rows: 100,
                    row_len: padded_row - 2,
                    line_len: padded_row - 2,
                    lines_per_row: 1,
                    padded_row,
                    line_pad_base: vec![1],
                    node_lo: 1,
                    node_hi: 1,
                    band,
                    windows: 2,
                    scalar_bytes,
                    band_places: 0,
                    cache_len: 0,
                };
                let places = band * padded_row;
                let skewed = lay.skewed(places);
                assert!(skewed >= places && (skewed - places) * scalar_bytes < PAGE);
                assert_eq!(skewed * scalar_bytes % PAGE, BLOCK_SKEW, "{places} places");
            }
        }
    }
}

/// The two slots of a face share their corners, whichever is read first; a second
/// difference is formed with its centre once; other shapes keep their signed sums.
#[test]
fn kinds_form_their_slots_inside_the_kernel() {
    let corners = [0, 10, 1, 11];
    let face = [face_slot(0, corners), face_slot(1, corners)];
    assert_eq!(
        in_kernel(&face, &[eval(vec![0, 1])]),
        Some(InKernel::Corners)
    );
    assert_eq!(
        in_kernel(&face, &[eval(vec![1, 0]), eval(vec![0])]),
        Some(InKernel::Corners)
    );
    for (first, second) in [(0, 1), (1, 0)] {
        let (a, b) = (&face[first], &face[second]);
        let c = corner_order(a, Some(b)).map(|t| t.offset);
        let sign = |sp: &SlotPlan<f64>, o: isize| {
            let k = sp.taps.sources.iter().position(|t| t.offset == o).unwrap();
            if k < sp.taps.groups[0].pos {
                1
            } else {
                -1
            }
        };
        assert_eq!(c.map(|o| sign(a, o)), [1, 1, -1, -1], "first read");
        assert_eq!(c.map(|o| sign(b, o)), [1, -1, 1, -1], "second read");
    }
    // Two slots over different corners are no face.
    let apart = [face_slot(0, corners), face_slot(1, [0, 10, 2, 12])];
    assert_eq!(in_kernel(&apart, &[eval(vec![0, 1])]), None);

    let second = |offsets: [isize; 3]| {
        let points =
            SignedSum::factorise(&[(offsets[0], 1.0), (offsets[1], -2.0), (offsets[2], 1.0)]);
        SlotPlan {
            key: SlotAt::D2(0, 0),
            taps: points.map(|&offset| Tap { offset }),
            points: PlannedSum::new(points, node_offset),
        }
    };
    let bends = [second([-10, 0, 10])];
    let bend = || eval_of(vec![0], SlotOrders::SECOND);
    assert_eq!(in_kernel(&bends, &[bend()]), Some(InKernel::Centred));
    let edge = |a: isize| {
        let points = SignedSum::factorise(&[(a, -1.0), (a + 1, 1.0)]);
        SlotPlan {
            key: SlotAt::D1(1),
            taps: points.map(|&offset| Tap { offset }),
            points: PlannedSum::new(points, node_offset),
        }
    };
    assert_eq!(
        in_kernel(&[edge(0)], &[eval(vec![0])]),
        Some(InKernel::Signed(1, 1))
    );

    // A kind whose evaluation reads an order its slots' source does not stand for (the
    // kernels have no code for it there) forms its slots in rows instead.
    let first = SlotOrders::FIRST;
    assert_eq!(in_kernel(&bends, &[eval_of(vec![0], first)]), None);
    let value_and_first = SlotOrders::VALUE.union(first);
    assert_eq!(
        in_kernel(&[edge(0)], &[eval_of(vec![0], value_and_first)]),
        None
    );
    let face_evals = [eval(vec![0, 1]), eval_of(vec![0], value_and_first)];
    assert_eq!(in_kernel(&face, &face_evals), None);
}
