//! Frames as Wavefront OBJ files.
//!
//! Vertices are the nodes of Q (in increasing node order), each with a `vt` texture
//! coordinate: its `q` normalised to `[0, 1]` over the grid's box (the first three axes).
//! Elements depend on the dimension of Q:
//!
//! - `M = 1`: polylines (`l`) along every run of consecutive nodes of Q;
//! - `M = 2`: one quad (`f`) per cell whose four corners are in Q, counter-clockwise in
//!   `(q_0, q_1)`;
//! - `M = 3`: the boundary faces of the cells in Q (faces that belong to one such cell only),
//!   so a solid shows its surface;
//! - `M > 3`: vertices only.
//!
//! Positions in R^N are projected to R^3 by their first three coordinates (missing ones are
//! 0). When `N > 3` the remaining coordinates of each vertex follow its `v` line as a comment
//! line `#x c_3 c_4 …`, which OBJ readers skip and which keeps the file a valid OBJ.

use std::fmt::Write as _;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result, StatePart};
use crate::grid::Grid;
use crate::real::Real;

/// Writes one frame of positions `x` (one per grid node) as OBJ text.
pub fn write_obj<T: Real, const M: usize, const N: usize>(
    out: &mut impl Write,
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
) -> Result<()> {
    out.write_all(obj_string(grid, x, t)?.as_bytes())
        .map_err(|source| Error::Write {
            what: "an OBJ frame",
            source,
        })
}

/// One frame as OBJ text; see the module documentation for the layout.
///
/// Fails unless `x` has one entry per node, finite in Q, and `t` is finite: a frame never
/// holds a non-finite vertex.
pub fn obj_string<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
) -> Result<String> {
    check_frame(grid, x, t)?;
    let mut s = String::new();
    let _ = writeln!(s, "# frechet frame: M = {M}, N = {N}, t = {t}");
    if N > 3 {
        let _ = writeln!(
            s,
            "# lines `#x` hold coordinates 3..{N} of the vertex before them"
        );
    }
    let mut vertex = vec![0usize; grid.len()];
    let lo = grid.origin();
    let hi = grid.far_corner();
    let mut count = 0;
    for i in grid.nodes() {
        count += 1;
        vertex[i] = count;
        let p = x[i];
        let c = |d: usize| if d < N { p[d].to_f64() } else { 0.0 };
        let _ = writeln!(s, "v {} {} {}", c(0), c(1), c(2));
        if N > 3 {
            s.push_str("#x");
            for v in &p[3..] {
                let _ = write!(s, " {}", v.to_f64());
            }
            s.push('\n');
        }
    }
    for i in grid.nodes() {
        let q = grid.q(i);
        s.push_str("vt");
        for a in 0..M.min(3) {
            let span = (hi[a] - lo[a]).to_f64();
            let u = if span > 0.0 {
                (q[a] - lo[a]).to_f64() / span
            } else {
                0.0
            };
            let _ = write!(s, " {u}");
        }
        s.push('\n');
    }
    let strides = grid.strides();
    match M {
        1 => {
            let mut run: Vec<usize> = Vec::new();
            let flush = |run: &mut Vec<usize>, s: &mut String| {
                if run.len() >= 2 {
                    s.push('l');
                    for v in run.iter() {
                        let _ = write!(s, " {v}");
                    }
                    s.push('\n');
                }
                run.clear();
            };
            for i in 0..grid.len() {
                if grid.is_inside(i) {
                    run.push(vertex[i]);
                } else {
                    flush(&mut run, &mut s);
                }
            }
            flush(&mut run, &mut s);
        }
        2 => {
            for i in 0..grid.len() {
                if grid.cell_inside(i) {
                    let (a, b) = (strides[0], strides[1]);
                    face(&mut s, [i, i + a, i + a + b, i + b].map(|j| vertex[j]));
                }
            }
        }
        3 => {
            // A face normal to axis `a` at the low side of cell `i` separates cell `i` and
            // the cell before it along `a`; it is on the boundary if exactly one is in Q.
            for i in 0..grid.len() {
                let p = grid.multi_index(i);
                for a in 0..3 {
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    let counts = grid.counts();
                    if p[b] + 1 >= counts[b] || p[c] + 1 >= counts[c] {
                        continue;
                    }
                    let here = grid.cell_inside(i);
                    let before = p[a] > 0 && grid.cell_inside(i - strides[a]);
                    if here != before {
                        let (sb, sc) = (strides[b], strides[c]);
                        let mut quad = [i, i + sb, i + sb + sc, i + sc].map(|j| vertex[j]);
                        if here {
                            // Outward normal points to -a.
                            quad.reverse();
                        }
                        face(&mut s, quad);
                    }
                }
            }
        }
        _ => {}
    }
    Ok(s)
}

fn check_frame<T: Real, const M: usize, const N: usize>(
    grid: &Grid<T, M>,
    x: &[[T; N]],
    t: T,
) -> Result<()> {
    grid.check_len(x.len(), StatePart::Position)?;
    if !t.is_finite() {
        return Err(Error::NonFiniteTime { t: t.to_f64() });
    }
    match grid.first_non_finite(x) {
        Some((node, component)) => Err(Error::NonFiniteState {
            part: StatePart::Position,
            node,
            component,
        }),
        None => Ok(()),
    }
}

fn face(s: &mut String, quad: [usize; 4]) {
    let _ = writeln!(
        s,
        "f {0}/{0} {1}/{1} {2}/{2} {3}/{3}",
        quad[0], quad[1], quad[2], quad[3]
    );
}

/// Writes numbered frames `frame_00000.obj`, `frame_00001.obj`, … into a folder.
#[derive(Clone, Debug)]
pub struct FrameWriter {
    dir: PathBuf,
    next: usize,
}

impl FrameWriter {
    /// Creates the folder if needed; numbering starts at 0.
    pub fn new(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref();
        fs::create_dir_all(dir).map_err(|source| Error::Io {
            op: "create the frame folder",
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            next: 0,
        })
    }

    /// The folder frames go to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of frames written.
    pub fn written(&self) -> usize {
        self.next
    }

    /// Writes the next frame and returns its path. Fails, writing nothing, on a bad frame
    /// (see [`obj_string`]); an I/O error names the file.
    pub fn write<T: Real, const M: usize, const N: usize>(
        &mut self,
        grid: &Grid<T, M>,
        x: &[[T; N]],
        t: T,
    ) -> Result<PathBuf> {
        let text = obj_string(grid, x, t)?;
        let path = self.dir.join(format!("frame_{:05}.obj", self.next));
        if let Err(source) = fs::write(&path, text) {
            return Err(Error::Io {
                op: "write the frame",
                path,
                source,
            });
        }
        self.next += 1;
        Ok(path)
    }
}
